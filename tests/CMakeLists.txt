# tests/ mirrors the source folders. One GoogleTest executable per test file or small group, one
# CTest entry per executable: a process per file (not per test case), so kernel builds and
# CLBlast's per-process JIT are paid once per file. Each folder sets CTRLAVATAR_TEST_LAYER to the
# library of the layer it tests, and its tests link only that library: a layer that reaches up
# does not link.
add_library(ctrlavatar_test_support STATIC support/test_context.cpp)
target_link_libraries(ctrlavatar_test_support PUBLIC ctrlavatar_ocl GTest::gtest PRIVATE ctrlavatar_warnings)
target_compile_definitions(ctrlavatar_test_support PUBLIC
  CTRLAVATAR_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  CTRLAVATAR_BINARY_DIR="${PROJECT_BINARY_DIR}")

# SMPL-X-layout and glTF fixtures, generated at build time by tests/support/make_*_fixtures.py
# (numpy; Debian's /usr/bin/python3 has it) into the build tree: no binary fixture is committed.
set(CTRLAVATAR_NUMPY_PYTHON /usr/bin/python3 CACHE FILEPATH "A Python 3 with numpy, for the test fixtures")
execute_process(COMMAND ${CTRLAVATAR_NUMPY_PYTHON} -c "import numpy"
                RESULT_VARIABLE numpy_missing OUTPUT_QUIET ERROR_QUIET)
set(CTRLAVATAR_FIXTURE_DIR ${CMAKE_CURRENT_BINARY_DIR}/fixtures)
set(support ${CMAKE_CURRENT_SOURCE_DIR}/support)
if(numpy_missing)
  message(WARNING "ctrlavatar: ${CTRLAVATAR_NUMPY_PYTHON} has no numpy; the SMPL-X fixture tests will be skipped "
                  "(apt-get install python3-numpy, or set CTRLAVATAR_NUMPY_PYTHON)")
  set(CTRLAVATAR_FIXTURE_DIR "")
else()
  add_custom_command(
    OUTPUT ${CTRLAVATAR_FIXTURE_DIR}/stamp
    COMMAND ${CTRLAVATAR_NUMPY_PYTHON} ${support}/make_smplx_fixtures.py ${CTRLAVATAR_FIXTURE_DIR}
    COMMAND ${CTRLAVATAR_NUMPY_PYTHON} ${support}/make_gltf_fixtures.py ${CTRLAVATAR_FIXTURE_DIR}
    COMMAND ${CMAKE_COMMAND} -E touch ${CTRLAVATAR_FIXTURE_DIR}/stamp
    DEPENDS ${support}/make_smplx_fixtures.py ${support}/make_gltf_fixtures.py
    COMMENT "Generating SMPL-X-layout and glTF test fixtures with numpy")
  add_custom_target(test_fixtures DEPENDS ${CTRLAVATAR_FIXTURE_DIR}/stamp)
endif()

# ctrlavatar_add_test(NAME SOURCES...): links CTRLAVATAR_TEST_LAYER (set by the calling folder).
function(ctrlavatar_add_test name)
  if(NOT CTRLAVATAR_TEST_LAYER)
    message(FATAL_ERROR "${CMAKE_CURRENT_SOURCE_DIR}: set CTRLAVATAR_TEST_LAYER before ctrlavatar_add_test(${name})")
  endif()
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE ${CTRLAVATAR_TEST_LAYER} ctrlavatar_test_support GTest::gtest_main ctrlavatar_warnings)
  target_compile_definitions(${name} PRIVATE CTRLAVATAR_GEOMETRY_FIXTURES="${CTRLAVATAR_FIXTURE_DIR}")
  # The test files themselves at -O1 (the library they test stays at the build's -O3): a third
  # less compile time per file, and their host references still run at optimised speed.
  target_compile_options(${name} PRIVATE $<$<CONFIG:Release>:-O1>)
  if(TARGET test_fixtures)
    add_dependencies(${name} test_fixtures)
  endif()
  add_test(NAME ${name} COMMAND ${name})
  set_tests_properties(${name} PROPERTIES TIMEOUT 900)
endfunction()

# A test that runs the CLI: CTRLAVATAR_CLI names the executable.
function(ctrlavatar_uses_cli name)
  target_compile_definitions(${name} PRIVATE CTRLAVATAR_CLI="$<TARGET_FILE:ctrlavatar>")
  add_dependencies(${name} ctrlavatar)
endfunction()

# The folders to build (a subset for quick local runs); each has its own CMakeLists.txt.
set(CTRLAVATAR_TEST_FOLDERS "host/base;host/ocl;nn;geometry/mesh;geometry/io;geometry/body;geometry/fields;geometry/deform;geometry/dataset;geometry/avatar;geometry/synth;render;host/stages;host/cli;layering;format"
    CACHE STRING "test folders to build (subset for quick local runs)")
foreach(part ${CTRLAVATAR_TEST_FOLDERS})
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${part}/CMakeLists.txt)
    add_subdirectory(${part})
  endif()
endforeach()

# Every reader fuzzer replays the kept corpus under ASan + UBSan (tools/fuzz.sh 0); fuzzing for
# real is `bash tools/fuzz.sh 600`. tests/fuzz is a CMake project of its own (clang).
find_program(CTRLAVATAR_CLANGXX clang++)
if(CTRLAVATAR_CLANGXX)
  add_test(NAME fuzz_corpus_replay COMMAND bash ${PROJECT_SOURCE_DIR}/tools/fuzz.sh 0
           WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  set_tests_properties(fuzz_corpus_replay PROPERTIES TIMEOUT 900
                       ENVIRONMENT "CTRLAVATAR_FUZZ_BUILD=${PROJECT_BINARY_DIR}/fuzz")
endif()

# One GoogleTest executable per test file, one CTest entry per executable: a process per file
# (not per test case), so kernel builds and CLBlast's per-process JIT are paid once per file.
add_library(ctrlavatar_test_support STATIC support/test_context.cpp)
target_link_libraries(ctrlavatar_test_support PUBLIC ctrlavatar_lib GTest::gtest PRIVATE ctrlavatar_warnings)
target_compile_definitions(ctrlavatar_test_support PUBLIC
  CTRLAVATAR_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  CTRLAVATAR_BINARY_DIR="${PROJECT_BINARY_DIR}")

function(ctrlavatar_add_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE ctrlavatar_test_support GTest::gtest_main ctrlavatar_warnings)
  add_test(NAME ${name} COMMAND ${name})
  set_tests_properties(${name} PROPERTIES TIMEOUT 900)
endfunction()

add_subdirectory(host)
# One folder per library part; each has its own CMakeLists.txt with ctrlavatar_add_test() calls.
set(CTRLAVATAR_TEST_PARTS "nn;geometry;render;dataset;deformer;labels;synth" CACHE STRING "test folders to build (subset for quick local runs)")
foreach(part ${CTRLAVATAR_TEST_PARTS})
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${part}/CMakeLists.txt)
    add_subdirectory(${part})
  endif()
endforeach()

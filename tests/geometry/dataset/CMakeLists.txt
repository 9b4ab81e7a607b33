ctrlavatar_add_test(test_mesh_io mesh_io_test.cpp gltf_scan_test.cpp)
ctrlavatar_add_test(test_subject subject_test.cpp)
add_dependencies(test_subject ctrlavatar)

# Every reader fuzzer replays the kept corpus under ASan + UBSan (tools/fuzz.sh 0); fuzzing for
# real is `bash tools/fuzz.sh 600`.
find_program(CTRLAVATAR_CLANGXX clang++)
if(CTRLAVATAR_CLANGXX)
  add_test(NAME fuzz_corpus_replay COMMAND bash ${PROJECT_SOURCE_DIR}/tools/fuzz.sh 0
           WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  set_tests_properties(fuzz_corpus_replay PROPERTIES TIMEOUT 900
                       ENVIRONMENT "CTRLAVATAR_FUZZ_BUILD=${PROJECT_BINARY_DIR}/fuzz")
endif()

# The X-Humans / CustomHumans importer (Python + numpy) on synthetic trees, checked by the CLI.
if(EXISTS /usr/bin/python3)
  add_test(NAME test_import_subject COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/import_subject_test.py)
  set_tests_properties(test_import_subject PROPERTIES TIMEOUT 300 ENVIRONMENT "CTRLAVATAR_CLI=$<TARGET_FILE:ctrlavatar>")
endif()

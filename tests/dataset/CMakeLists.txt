ctrlavatar_add_test(test_mesh_io mesh_io_test.cpp)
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

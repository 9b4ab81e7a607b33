# geometry/dataset: subjects on disk (with `ctrlavatar check`), training samples.
set(CTRLAVATAR_TEST_LAYER ctrlavatar_geometry)
ctrlavatar_add_test(test_subject subject_test.cpp)
add_dependencies(test_subject ctrlavatar)
ctrlavatar_add_test(test_point_sampling point_sampling_test.cpp)

# The X-Humans / CustomHumans importer (Python + numpy) on synthetic trees, checked by the CLI.
if(EXISTS /usr/bin/python3)
  add_test(NAME test_import_subject COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/import_subject_test.py)
  set_tests_properties(test_import_subject PROPERTIES TIMEOUT 300 ENVIRONMENT "CTRLAVATAR_CLI=$<TARGET_FILE:ctrlavatar>")
endif()
ctrlavatar_add_test(test_pose_schema pose_schema_test.cpp)

# The C++ sources are formatted with .clang-format (tools/check_format.py); and the check itself
# names a planted mis-formatted file in a temporary tree.
add_test(NAME test_format COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/tools/check_format.py --root ${PROJECT_SOURCE_DIR})
add_test(NAME test_format_planted COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/planted_format_test.py
                                          ${PROJECT_SOURCE_DIR})
set_tests_properties(test_format test_format_planted PROPERTIES TIMEOUT 300)

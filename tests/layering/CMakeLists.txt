# The layering rule (tools/check_layering.py): every include of the tree points down; and the
# check itself fails on planted upward includes in a temporary copy of the tree.
add_test(NAME test_layering COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/tools/check_layering.py --root ${PROJECT_SOURCE_DIR})
add_test(NAME test_layering_planted COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/planted_violation_test.py
                                            ${PROJECT_SOURCE_DIR})
set_tests_properties(test_layering test_layering_planted PROPERTIES TIMEOUT 120)

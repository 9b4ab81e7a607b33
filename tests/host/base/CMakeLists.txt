set(CTRLAVATAR_TEST_LAYER ctrlavatar_base)
ctrlavatar_add_test(test_base base_test.cpp)

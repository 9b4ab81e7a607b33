set(CTRLAVATAR_TEST_LAYER ctrlavatar_nn)
# nn/: gradient checks of every op (+ mutation tests), whole networks (configs, MLPs, tangents),
# training (Adam, fitting, determinism, checkpoints). Three processes: each pays its kernel builds.
ctrlavatar_add_test(test_nn_ops ops_test.cpp)
ctrlavatar_add_test(test_nn_mlp mlp_test.cpp)
ctrlavatar_add_test(test_nn_train train_test.cpp)
# The tiled and CLBlast paths against host products and the reference path; and the whole-network
# finite-difference checks once more on the reference path (the default run takes the tiled one).
ctrlavatar_add_test(test_nn_paths paths_test.cpp fused_mlp_test.cpp)
add_test(NAME test_nn_mlp_reference_path COMMAND test_nn_mlp)
set_tests_properties(test_nn_mlp_reference_path PROPERTIES TIMEOUT 900 ENVIRONMENT CTRLAVATAR_NN_PATH=reference)

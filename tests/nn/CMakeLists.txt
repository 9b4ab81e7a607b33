# nn/: gradient checks of every op (+ mutation tests), whole networks (configs, MLPs, tangents),
# training (Adam, fitting, determinism, checkpoints). Three processes: each pays its kernel builds.
ctrlavatar_add_test(test_nn_ops ops_test.cpp)
ctrlavatar_add_test(test_nn_mlp mlp_test.cpp)
ctrlavatar_add_test(test_nn_train train_test.cpp)

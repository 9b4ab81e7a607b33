set(CTRLAVATAR_TEST_LAYER ctrlavatar_geometry)
# The avatar model and its losses against float64 host references; one executable (one process:
# the kernels build once).
ctrlavatar_add_test(test_avatar avatar_model_test.cpp avatar_loss_test.cpp geometry_step_test.cpp)
# Posing by IDN⁻¹ (fixed point, Newton fallback, weights, LBS) against float64 host solves.
ctrlavatar_add_test(test_avatar_posing avatar_posing_test.cpp)
# The canonical mesh's acceptance: area kept, Euler characteristic, five fingers apart per hand.
ctrlavatar_add_test(test_canonical_checks canonical_checks_test.cpp)
# The canonical mesh's hands from the body: the blended field against float64 references, and a
# mitten network extracted with five fingers apart.
ctrlavatar_add_test(test_body_hands body_hands_test.cpp)
# A glTF rig's SMPL-X-layout proxy (the MakeHuman body and its joint map): poses as the rig does.
ctrlavatar_add_test(test_rig_proxy rig_proxy_test.cpp)

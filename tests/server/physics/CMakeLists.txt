kwsim_add_test(test_physics_fsm SOURCES fsm_test.cc LIBS kwsim_physics kwsim_test_alloc TIMEOUT 30)
kwsim_add_test(test_physics_fixtures SOURCES fixtures_test.cc LIBS kwsim_physics kwsim_test_alloc TIMEOUT 30)
kwsim_add_test(test_physics_feed_model SOURCES feed_model_test.cc LIBS kwsim_physics kwsim_test_alloc TIMEOUT 30)
# Replaces the global operator new to count allocations, so it is a binary
# of its own.
kwsim_add_test(test_physics_no_alloc SOURCES no_alloc_test.cc LIBS kwsim_physics kwsim_test_alloc TIMEOUT 30)
kwsim_add_test(test_physics_passivity SOURCES passivity_test.cc LIBS kwsim_physics kwsim_test_alloc TIMEOUT 30)

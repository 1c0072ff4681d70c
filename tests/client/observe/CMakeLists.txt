kwsim_add_test(test_client_observe SOURCES observe_test.cc LIBS kwsim_sim kwsim_test_support TIMEOUT 300 SERIAL)
add_dependencies(test_client_observe kwsim-server kwsim-observe)

kwsim_add_test(test_client_replay SOURCES replay_e2e_test.cc LIBS kwsim_client_core kwsim_replay kwsim_mcap kwsim_sim kwsim_test_support TIMEOUT 300 SERIAL)
add_dependencies(test_client_replay kwsim-server kwsim-record kwsim-replay)

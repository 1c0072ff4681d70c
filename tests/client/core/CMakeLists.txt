kwsim_add_test(test_client_core SOURCES session_mirror_test.cc command_client_test.cc
               LIBS kwsim_client_core kwsim_validate kwsim_sim kwsim_test_support TIMEOUT 300 SERIAL)
add_dependencies(test_client_core kwsim-server)
kwsim_add_test(test_session_mirror_resync SOURCES session_mirror_resync_test.cc
               LIBS kwsim_client_core kwsim_test_support TIMEOUT 60)

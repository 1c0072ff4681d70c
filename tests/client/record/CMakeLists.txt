kwsim_add_test(test_client_record SOURCES seq_gaps_test.cc record_e2e_test.cc
               LIBS kwsim_record kwsim_sim kwsim_test_support kwsim_test_node_mcap TIMEOUT 300 SERIAL)
add_dependencies(test_client_record kwsim-server kwsim-record)

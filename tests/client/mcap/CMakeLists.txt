# test_client_mcap: the MCAP writer and reader, and a cross-check with the Node.js readers
# (tests/node/mcap_check.mjs, run through kwsim_test_node_mcap). SERIAL: it forks and runs node.
kwsim_add_test(test_client_mcap SOURCES mcap_test.cc node_check_test.cc
               LIBS kwsim_mcap kwsim_test_node_mcap nlohmann_json::nlohmann_json TIMEOUT 300 SERIAL)

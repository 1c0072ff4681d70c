# Process faults on loopback (issue 12, point 2): every client SIGKILLed and
# restarted mid-drilling, then the server killed and restarted under its
# clients. Real processes, real Cyclone DDS; release-only (timing figures),
# SERIAL (a dozen processes on the CI's 2 cores).
find_package(Threads REQUIRED)
kwsim_add_test(test_faults_process SOURCES process_faults_test.cc
               LIBS kwsim_dds kwsim_sim kwsim_mcap kwsim_test_support nlohmann_json::nlohmann_json Threads::Threads
               TIMEOUT 240 SERIAL LABELS release-only)
add_dependencies(test_faults_process kwsim-server kwsim-observe kwsim-display kwsim-gui kwsim-xray kwsim-record
                 kwsim-report kwsim-command)

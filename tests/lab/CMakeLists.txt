# Several hosts on one machine: network namespaces joined by veth pairs to a
# bridge, each running kwsim programs with deploy/cyclonedds-lab.xml pinned to
# its own interface. Needs root (ip netns, nft); skips where the kernel refuses.
kwsim_add_test(test_lab_netns SOURCES netns_lab_test.cc
               LIBS kwsim_mcap kwsim_dds kwsim_sim kwsim_test_support nlohmann_json::nlohmann_json
               TIMEOUT 240 SERIAL LABELS release-only)
add_dependencies(test_lab_netns kwsim-server kwsim-record kwsim-observe kwsim-display kwsim-gui kwsim-xray)

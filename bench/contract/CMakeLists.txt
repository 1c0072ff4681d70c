# kwsim-bench-contract: the docs/protocol.md figures measured against the real
# kwsim-server and kwsim-observe binaries (ToolState delivery, command reply
# latency, remote-device loop latency vs ddsperf, fluoroscopy rate beside the servo's p99, the display's
# frame and re-mesh times and the servo's p99 with the display and GUI beside it).
add_executable(kwsim-bench-contract contract_bench.cc)
target_link_libraries(kwsim-bench-contract PRIVATE kwsim_client_core kwsim_validate kwsim_dds kwsim_bench_support
                      CLI11::CLI11 nlohmann_json::nlohmann_json Threads::Threads kwsim_test_support kwsim_warnings)
add_dependencies(kwsim-bench-contract kwsim-server kwsim-observe kwsim-xray kwsim-display kwsim-gui)

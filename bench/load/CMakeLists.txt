add_executable(kwsim-bench-load load_bench.cc)
target_link_libraries(kwsim-bench-load PRIVATE kwsim_dds kwsim_rt kwsim_bench_support CLI11::CLI11
                      nlohmann_json::nlohmann_json Threads::Threads kwsim_warnings)
# It runs these programs from build/bin, next to itself.
add_dependencies(kwsim-bench-load kwsim-server kwsim-record kwsim-xray kwsim-display kwsim-command)

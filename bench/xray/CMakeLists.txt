# kwsim-bench-xray: DRR cost on the default phantom.
add_executable(kwsim-bench-xray xray_bench.cc)
target_link_libraries(kwsim-bench-xray PRIVATE kwsim_xray kwsim_bench_support CLI11::CLI11 kwsim_warnings)

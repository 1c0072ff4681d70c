add_library(kwsim_test_support STATIC subprocess.cc stall_probe.cc xvfb.cc)
target_include_directories(kwsim_test_support PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(kwsim_test_support PUBLIC Threads::Threads PRIVATE kwsim_warnings)

# Replaces global operator new/delete: link only into allocation tests.
add_library(kwsim_test_alloc STATIC alloc_counter.cc)
target_include_directories(kwsim_test_alloc PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(kwsim_test_alloc PRIVATE kwsim_warnings)
target_compile_options(kwsim_test_alloc PRIVATE -Wno-mismatched-new-delete)

add_library(kwsim_test_support STATIC subprocess.cc stall_probe.cc xvfb.cc)
target_include_directories(kwsim_test_support PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(kwsim_test_support PUBLIC Threads::Threads PRIVATE kwsim_warnings)

# Replaces global operator new/delete: link only into allocation tests.
add_library(kwsim_test_alloc STATIC alloc_counter.cc)
target_include_directories(kwsim_test_alloc PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(kwsim_test_alloc PRIVATE kwsim_warnings)
target_compile_options(kwsim_test_alloc PRIVATE -Wno-mismatched-new-delete)

# The Node.js MCAP cross-check (tests/node), for the recorder's and the MCAP library's tests.
find_program(KWSIM_NODE_EXECUTABLE node)
if(NOT KWSIM_NODE_EXECUTABLE)
  set(KWSIM_NODE_EXECUTABLE "")  # the check then fails, saying node is missing
endif()
add_library(kwsim_test_node_mcap STATIC node_mcap.cc)
target_include_directories(kwsim_test_node_mcap PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_definitions(kwsim_test_node_mcap PRIVATE KWSIM_NODE_EXECUTABLE="${KWSIM_NODE_EXECUTABLE}"
                           KWSIM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_link_libraries(kwsim_test_node_mcap PUBLIC GTest::gtest nlohmann_json::nlohmann_json PRIVATE kwsim_warnings)

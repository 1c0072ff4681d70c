# kwsim-observe: the reference client and the instructor's terminal tool.
add_executable(kwsim-observe main.cc)
target_link_libraries(kwsim-observe PRIVATE kwsim_client_core CLI11::CLI11 nlohmann_json::nlohmann_json kwsim_warnings)

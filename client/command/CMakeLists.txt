# kwsim-command: one Command from a script or a terminal (shots, the
# fluoroscopy pedal, reset, scenarios, parameters, wires), its reply printed.
add_executable(kwsim-command main.cc)
target_link_libraries(kwsim-command PRIVATE kwsim_client_core kwsim_xray CLI11::CLI11 kwsim_warnings)

# kwsim-replay: a recorded session back onto DDS, as the server published it.
add_library(kwsim_replay STATIC player.cc)
target_include_directories(kwsim_replay PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(kwsim_replay PUBLIC kwsim_mcap kwsim_dds PRIVATE kwsim_warnings)
add_executable(kwsim-replay main.cc)
target_link_libraries(kwsim-replay PRIVATE kwsim_replay kwsim_rt CLI11::CLI11 kwsim_warnings)

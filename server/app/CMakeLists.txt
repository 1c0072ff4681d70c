add_library(kwsim_server_app STATIC servo.cc comm.cc remote_device.cc bone_mesher.cc volume_export_job.cc)
target_include_directories(kwsim_server_app PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(kwsim_server_app PUBLIC kwsim_sim kwsim_dds kwsim_validate kwsim_rt Threads::Threads
                      PRIVATE kwsim_warnings)

add_executable(kwsim-server main.cc)
target_link_libraries(kwsim-server PRIVATE kwsim_server_app CLI11::CLI11 nlohmann_json::nlohmann_json kwsim_warnings)

# kwsim-desk-device: the haptic device for users without a haptic arm, for
# kwsim-server --device remote. kwsim_desk: what the program is made of and
# the tests link (kinematics, the 1 kHz DeviceInput publisher, controls,
# scripts, the force views); the ImGui drawing and main are the program's.
add_library(kwsim_desk STATIC motion.cc publisher.cc controls.cc script.cc view.cc server_link.cc)
target_include_directories(kwsim_desk PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(kwsim_desk PUBLIC kwsim_dds kwsim_math kwsim_rt Threads::Threads
                      PRIVATE kwsim_validate nlohmann_json::nlohmann_json kwsim_warnings)
add_executable(kwsim-desk-device main.cc ui.cc glfw_input.cc)
target_link_libraries(kwsim-desk-device PRIVATE kwsim_desk kwsim_client_core kwsim_client_gl kwsim_imgui kwsim_rt
                      CLI11::CLI11 kwsim_warnings)

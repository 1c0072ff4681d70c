# kwsim_gui: the touch GUI's testable core — the model (controls, command log,
# enable rules, pedal schedule), the session mirror into it, the FSM
# diagram's geometry, the script runner and the state JSON; no GL.
# kwsim-gui: the program (Dear ImGui on GLFW + OpenGL 3.3, fed by DDS).
add_library(kwsim_gui STATIC model.cc session_view.cc fsm_diagram.cc script.cc state_json.cc)
target_include_directories(kwsim_gui PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(kwsim_gui PUBLIC kwsim_client_core kwsim_validate nlohmann_json::nlohmann_json PRIVATE kwsim_warnings)

add_executable(kwsim-gui main.cc view.cc xray_texture.cc)
target_link_libraries(kwsim-gui PRIVATE kwsim_gui kwsim_imgui kwsim_client_gl kwsim_client_core kwsim_rt opencv_imgcodecs
                      CLI11::CLI11 kwsim_warnings)

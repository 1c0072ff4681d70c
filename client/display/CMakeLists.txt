# kwsim_display_surfaces: bone, skin and risk-structure surfaces from the
# live volume, re-meshed per edited brick, packed per chunk for the GPU.
add_library(kwsim_display_surfaces STATIC surface_store.cc)
target_include_directories(kwsim_display_surfaces PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(kwsim_display_surfaces PUBLIC kwsim_volume PRIVATE kwsim_warnings)

# ---- kwsim-display (below: the display's own targets) ----
# kwsim_display_view: the camera, stereo and scene definitions (pure, no GL:
# tests and other renderers use them); kwsim_display_gl: the renderer, the
# overlay and the program's loop; kwsim-display: the program.
add_library(kwsim_display_view STATIC camera.cc stereo.cc scene.cc)
target_include_directories(kwsim_display_view PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(kwsim_display_view PUBLIC kwsim_client_core kwsim_math kwsim_mesh PRIVATE kwsim_warnings)
add_library(kwsim_display_gl STATIC renderer.cc overlay.cc app.cc)
target_link_libraries(kwsim_display_gl PUBLIC kwsim_display_view kwsim_display_surfaces kwsim_client_gl kwsim_imgui
                      nlohmann_json::nlohmann_json Threads::Threads PRIVATE kwsim_warnings)
add_executable(kwsim-display main.cc)
target_link_libraries(kwsim-display PRIVATE kwsim_display_gl CLI11::CLI11 kwsim_warnings)

# kwsim-display: the pure camera/stereo/scene definitions, then end to end
# under Xvfb + Mesa against the real kwsim-server (SERIAL: each starts the
# server, Xvfb and several display processes).
kwsim_add_test(test_display_view SOURCES view_test.cc LIBS kwsim_display_view TIMEOUT 60)
set(_display_e2e_libs kwsim_client_core kwsim_sim kwsim_test_support opencv_core opencv_imgcodecs nlohmann_json::nlohmann_json)
kwsim_add_test(test_display_mono SOURCES mono_test.cc LIBS ${_display_e2e_libs} TIMEOUT 300 SERIAL)
kwsim_add_test(test_display_stereo SOURCES stereo_test.cc LIBS ${_display_e2e_libs} TIMEOUT 300 SERIAL LABELS release-only)
kwsim_add_test(test_display_drilling SOURCES drilling_test.cc LIBS ${_display_e2e_libs} TIMEOUT 300 SERIAL LABELS release-only)
find_package(OpenCV REQUIRED COMPONENTS core imgcodecs)
kwsim_add_test(test_display_meshes SOURCES mesh_e2e_test.cc LIBS ${_display_e2e_libs} TIMEOUT 300 SERIAL)
foreach(t test_display_mono test_display_stereo test_display_drilling test_display_meshes)
  target_include_directories(${t} SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
  add_dependencies(${t} kwsim-server kwsim-display)
endforeach()
# The surfaces: re-meshed bricks against a from-scratch mesh.
kwsim_add_test(test_display_surface_store SOURCES surface_store_test.cc LIBS kwsim_display_surfaces TIMEOUT 120)
# --meshes: the file meshes' loading and placement (no GL), then drawn under Xvfb.
kwsim_add_test(test_display_file_meshes SOURCES file_meshes_test.cc LIBS kwsim_display_view TIMEOUT 60)

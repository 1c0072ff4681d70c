# kwsim-gui: its model without a window; the program under Xvfb + Mesa
# against a real kwsim-server (and kwsim-xray) on an isolated DDS domain.
kwsim_add_test(test_gui_model SOURCES model_test.cc LIBS kwsim_gui kwsim_validate)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
kwsim_add_test(test_gui_e2e SOURCES gui_e2e_test.cc
               LIBS kwsim_client_core kwsim_sim kwsim_test_support opencv_imgcodecs opencv_imgproc nlohmann_json::nlohmann_json
               TIMEOUT 300 SERIAL)
target_include_directories(test_gui_e2e SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
add_dependencies(test_gui_e2e kwsim-server kwsim-gui kwsim-xray)

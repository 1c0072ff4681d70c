# kwsim-tracker: estimation on rendered images (in process), calibration and
# the video -> HandPose stream and the server following it (real processes,
# real DDS).
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs videoio calib3d aruco)
kwsim_add_test(test_client_tracker SOURCES tracker_test.cc
               LIBS kwsim_tracker kwsim_test_support TIMEOUT 120)
add_dependencies(test_client_tracker kwsim-tracker)
kwsim_add_test(test_client_tracker_e2e SOURCES tracker_e2e_test.cc
               LIBS kwsim_tracker kwsim_client_core kwsim_dds kwsim_sim kwsim_test_support TIMEOUT 180 SERIAL)
add_dependencies(test_client_tracker_e2e kwsim-tracker kwsim-server)
kwsim_add_test(test_client_tracker_render SOURCES tracker_render_test.cc LIBS kwsim_test_support TIMEOUT 120)
add_dependencies(test_client_tracker_render kwsim-tracker)

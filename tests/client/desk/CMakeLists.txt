# kwsim-desk-device: its kinematics and controls, the allocation-free loop,
# scripts, and the program driving a real kwsim-server --device remote
# through #1, #2, #3 under Xvfb.
kwsim_add_test(test_desk_motion SOURCES motion_test.cc LIBS kwsim_desk TIMEOUT 60)
kwsim_add_test(test_desk_alloc SOURCES publisher_alloc_test.cc LIBS kwsim_desk kwsim_validate kwsim_test_alloc
               kwsim_test_support TIMEOUT 60 SERIAL)
kwsim_add_test(test_desk_script SOURCES script_test.cc LIBS kwsim_desk kwsim_test_support TIMEOUT 120 SERIAL)
add_dependencies(test_desk_script kwsim-desk-device)
# kwsim_client_gl for OpenCV's headers (the screenshot is read back with imread).
kwsim_add_test(test_desk_device SOURCES desk_device_test.cc
               LIBS kwsim_sim kwsim_dds kwsim_client_gl kwsim_test_support opencv_imgcodecs nlohmann_json::nlohmann_json
               TIMEOUT 300 SERIAL LABELS release-only)
add_dependencies(test_desk_device kwsim-server kwsim-desk-device)

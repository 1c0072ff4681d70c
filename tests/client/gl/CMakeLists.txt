# Under Xvfb + Mesa (each test starts its own X server).
kwsim_add_test(test_client_gl_window SOURCES window_test.cc LIBS kwsim_client_gl kwsim_test_support opencv_imgcodecs)

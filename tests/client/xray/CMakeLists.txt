kwsim_add_test(test_xray_drr SOURCES drr_test.cc LIBS kwsim_xray TIMEOUT 120)
kwsim_add_test(test_xray_batch SOURCES batch_test.cc LIBS kwsim_xray kwsim_volume opencv_imgcodecs kwsim_test_support TIMEOUT 180)
add_dependencies(test_xray_batch kwsim-xray)

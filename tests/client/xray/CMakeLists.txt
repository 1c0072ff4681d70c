kwsim_add_test(test_xray_drr SOURCES drr_test.cc LIBS kwsim_xray TIMEOUT 120)
kwsim_add_test(test_xray_batch SOURCES batch_test.cc LIBS kwsim_xray kwsim_volume opencv_imgcodecs kwsim_test_support TIMEOUT 180)
add_dependencies(test_xray_batch kwsim-xray)
# Against plastimatch's drr (skipped when /usr/bin/plastimatch is missing);
# SERIAL: it spawns plastimatch, which takes every core.
kwsim_add_test(test_xray_plastimatch SOURCES plastimatch_test.cc LIBS kwsim_xray kwsim_volume kwsim_test_support
               TIMEOUT 300 SERIAL)
kwsim_add_test(test_xray_live SOURCES live_test.cc LIBS kwsim_xray kwsim_client_core kwsim_sim kwsim_test_support opencv_imgcodecs TIMEOUT 300 SERIAL)
add_dependencies(test_xray_live kwsim-server kwsim-xray)
kwsim_add_test(test_xray_frame_cache SOURCES frame_cache_test.cc LIBS kwsim_xray TIMEOUT 120)

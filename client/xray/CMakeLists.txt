# kwsim_xray: the X-ray client's image generation (C-arm geometry, DRR by
# exact voxel traversal, the fluoroscopy look, DICOM files); kwsim-xray: the program.
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
find_package(GDCM REQUIRED CONFIG)
add_library(kwsim_xray STATIC carm.cc drr.cc frame_cache.cc look.cc dicom.cc)
# The live client on DDS (through the client library).
add_library(kwsim_xray_live STATIC live.cc)
target_link_libraries(kwsim_xray_live PUBLIC kwsim_xray kwsim_client_core kwsim_validate opencv_imgcodecs PRIVATE kwsim_warnings)
target_include_directories(kwsim_xray PUBLIC ${PROJECT_SOURCE_DIR})
target_include_directories(kwsim_xray SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS} ${GDCM_INCLUDE_DIRS})
target_link_libraries(kwsim_xray PUBLIC kwsim_volume kwsim_math opencv_core opencv_imgproc gdcmMSFF Threads::Threads
                      PRIVATE kwsim_warnings)
add_executable(kwsim-xray main.cc)
target_link_libraries(kwsim-xray PRIVATE kwsim_xray kwsim_xray_live kwsim_rt opencv_imgcodecs CLI11::CLI11 kwsim_warnings)

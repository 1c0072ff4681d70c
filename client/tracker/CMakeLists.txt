# kwsim-tracker: the hand phantom tracked by a camera and printed ArUco
# markers (OpenCV aruco from Debian's contrib packages), HandPose over DDS.
# A client: common/ and DDS only, never server/ headers.
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs videoio calib3d aruco)
add_library(kwsim_tracker STATIC tracker.cc pose_filter.cc calibrate.cc synthetic.cc)
target_include_directories(kwsim_tracker PUBLIC ${PROJECT_SOURCE_DIR})
target_include_directories(kwsim_tracker SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
target_link_libraries(kwsim_tracker PUBLIC kwsim_math kwsim_config ${OpenCV_LIBS} PRIVATE kwsim_warnings)

add_executable(kwsim-tracker main.cc)
target_link_libraries(kwsim-tracker PRIVATE kwsim_tracker kwsim_dds kwsim_validate CLI11::CLI11 kwsim_warnings)

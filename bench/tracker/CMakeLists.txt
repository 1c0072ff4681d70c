# kwsim-bench-tracker: kwsim-tracker's frame time (detection + pose + filter).
find_package(OpenCV REQUIRED COMPONENTS core imgproc calib3d aruco)
add_executable(kwsim-bench-tracker tracker_bench.cc)
target_link_libraries(kwsim-bench-tracker PRIVATE kwsim_tracker kwsim_bench_support CLI11::CLI11 kwsim_warnings)

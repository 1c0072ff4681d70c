# kwsim_report_analysis: pure computation on the IDL structs (no DDS, no I/O).
# kwsim_report_output: plots (OpenCV), the HTML page and the JSON.
# kwsim-report: the program (recorded MCAP files or --live on DDS).
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)

add_library(kwsim_report_analysis STATIC analyzer.cc)
target_include_directories(kwsim_report_analysis PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(kwsim_report_analysis PUBLIC kwsim_idl kwsim_math PRIVATE kwsim_warnings)

add_library(kwsim_report_output STATIC plots.cc html.cc json.cc)
target_include_directories(kwsim_report_output SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
target_link_libraries(kwsim_report_output PUBLIC kwsim_report_analysis opencv_core opencv_imgproc opencv_imgcodecs
                      nlohmann_json::nlohmann_json PRIVATE kwsim_warnings)

set(_report_sources main.cc)
# The MCAP reader comes from another part of the project; until it exists the
# program's file mode says so.
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/mcap_source.cc)
  list(APPEND _report_sources mcap_source.cc)
endif()
add_executable(kwsim-report ${_report_sources})
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/mcap_source.cc)
  target_compile_definitions(kwsim-report PRIVATE KWSIM_REPORT_HAVE_MCAP=1)
endif()
target_link_libraries(kwsim-report PRIVATE kwsim_report_output kwsim_mcap kwsim_dds kwsim_rt CLI11::CLI11 kwsim_warnings)

# kwsim_mcap: the MCAP container (writer + reader), for the recorder, replay and report.
find_package(ZLIB REQUIRED)
add_library(kwsim_mcap STATIC writer.cc reader.cc)
target_include_directories(kwsim_mcap PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(kwsim_mcap PRIVATE PkgConfig::ZSTD ZLIB::ZLIB kwsim_warnings)

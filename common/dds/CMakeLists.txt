# The only place that talks to Cyclone's C API (DESIGN section 2).
add_library(kwsim_dds STATIC participant.cc qos.cc cdr.cc raw_reader.cc discovery.cc naming.cc)
target_include_directories(kwsim_dds PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(kwsim_dds PUBLIC kwsim_idl CycloneDDS::ddsc PRIVATE kwsim_warnings)

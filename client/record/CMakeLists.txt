# kwsim-record: every topic to MCAP (omgidl schemas, the CDR bytes as received).
# The schema text is idl/kwsim.idl itself, embedded at build time.
set(_idl ${PROJECT_SOURCE_DIR}/idl/kwsim.idl)
set(_idl_cc ${CMAKE_CURRENT_BINARY_DIR}/idl_text.cc)
add_custom_command(
  OUTPUT ${_idl_cc}
  COMMAND ${CMAKE_COMMAND} -DIN=${_idl} -DOUT=${_idl_cc} -P ${CMAKE_CURRENT_SOURCE_DIR}/embed_idl.cmake
  DEPENDS ${_idl} ${CMAKE_CURRENT_SOURCE_DIR}/embed_idl.cmake
  COMMENT "Embedding idl/kwsim.idl as the recordings' omgidl schema text")
add_library(kwsim_record STATIC recorder.cc seq_gaps.cc ${_idl_cc})
target_include_directories(kwsim_record PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_definitions(kwsim_record PRIVATE KWSIM_VERSION="${PROJECT_VERSION}")
target_link_libraries(kwsim_record PUBLIC kwsim_mcap kwsim_dds PRIVATE kwsim_warnings)

add_executable(kwsim-record main.cc)
target_link_libraries(kwsim-record PRIVATE kwsim_record kwsim_rt CLI11::CLI11 nlohmann_json::nlohmann_json kwsim_warnings)

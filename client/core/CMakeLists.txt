# kwsim_client_core: what every client is built on (DESIGN section 7) — the
# session mirror (Scene, volume with hash checks, wires, transition history,
# ToolState, ServerStatus, liveness) and the command client. DDS and common/
# only; never server/ headers.
add_library(kwsim_client_core STATIC session_mirror.cc command_client.cc)
target_include_directories(kwsim_client_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(kwsim_client_core PUBLIC kwsim_dds kwsim_volume kwsim_math kwsim_rt PRIVATE kwsim_validate kwsim_warnings)

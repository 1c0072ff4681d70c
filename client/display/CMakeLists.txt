# kwsim_display_surfaces: bone, skin and risk-structure surfaces from the
# live volume, re-meshed per edited brick, packed per chunk for the GPU.
add_library(kwsim_display_surfaces STATIC surface_store.cc)
target_include_directories(kwsim_display_surfaces PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(kwsim_display_surfaces PUBLIC kwsim_volume PRIVATE kwsim_warnings)

# ---- kwsim-display (below: the display's own targets) ----

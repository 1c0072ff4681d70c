# kwsim_mesh: triangle meshes from STL, OBJ and PLY files (assimp), in
# metres with the scenario's units and axes applied, and the scenario's
# "meshes" block that names them. Pure: no threads, no DDS.
# assimp's CMake config drags in draco and minizip targets Debian does not
# ship configs for; its pkg-config file is enough.
pkg_check_modules(ASSIMP REQUIRED IMPORTED_TARGET assimp)
add_library(kwsim_mesh STATIC mesh_io.cc mesh_spec.cc)
target_link_libraries(kwsim_mesh PUBLIC kwsim_math kwsim_config PRIVATE PkgConfig::ASSIMP kwsim_warnings)

# Tests of common/mesh (STL/OBJ/PLY import) and of its meshes in the
# server's Bullet contact world.
kwsim_add_test(test_mesh_io SOURCES mesh_io_test.cc LIBS kwsim_mesh TIMEOUT 30)
kwsim_add_test(test_mesh_contact SOURCES mesh_contact_test.cc LIBS kwsim_mesh kwsim_contact TIMEOUT 60)

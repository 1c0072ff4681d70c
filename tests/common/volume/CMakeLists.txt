kwsim_add_test(test_volume_core SOURCES volume_test.cc LIBS kwsim_volume PkgConfig::ZSTD TIMEOUT 60)
# Replaces the global operator new to count allocations: a binary of its own.
kwsim_add_test(test_volume_no_alloc SOURCES no_alloc_test.cc LIBS kwsim_volume kwsim_test_alloc TIMEOUT 60)
kwsim_add_test(test_volume_phantom SOURCES phantom_test.cc LIBS kwsim_volume TIMEOUT 120)
kwsim_add_test(test_volume_marching_cubes SOURCES marching_cubes_test.cc LIBS kwsim_volume kwsim_test_alloc TIMEOUT 60)
kwsim_add_test(test_volume_io SOURCES volume_io_test.cc LIBS kwsim_volume kwsim_test_alloc TIMEOUT 60)
kwsim_add_test(test_volume_export SOURCES volume_export_test.cc LIBS kwsim_volume kwsim_test_support TIMEOUT 60)
kwsim_add_test(test_volume_ct_import SOURCES ct_import_test.cc LIBS kwsim_volume TIMEOUT 120)

# Needs kwsim-fastdds-peer, built only where Fast DDS and fastddsgen are
# installed (interop/fastdds/CMakeLists.txt).
if(TARGET kwsim-fastdds-peer)
  kwsim_add_test(test_interop_fastdds SOURCES fastdds_interop_test.cc LIBS kwsim_dds kwsim_sim kwsim_test_support
                 TIMEOUT 180 SERIAL LABELS release-only)
  add_dependencies(test_interop_fastdds kwsim-server kwsim-fastdds-peer)
endif()

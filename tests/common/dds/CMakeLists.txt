add_executable(kwsim-test-dds-peer dds_peer.cc)
target_link_libraries(kwsim-test-dds-peer PRIVATE kwsim_dds kwsim_warnings)
target_include_directories(kwsim-test-dds-peer PRIVATE ${PROJECT_SOURCE_DIR})

kwsim_add_test(test_dds_layer SOURCES dds_layer_test.cc LIBS kwsim_dds kwsim_test_support TIMEOUT 180 LABELS dds SERIAL)
add_dependencies(test_dds_layer kwsim-test-dds-peer)
kwsim_add_test(test_dds_cdr SOURCES cdr_test.cc LIBS kwsim_dds kwsim_test_support TIMEOUT 120 LABELS dds)
kwsim_add_test(test_dds_naming SOURCES naming_test.cc LIBS kwsim_dds kwsim_test_support TIMEOUT 60 LABELS dds)

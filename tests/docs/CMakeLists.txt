# The wire-contract reference (docs/protocol.md) checked against the real
# server: the content hash recomputed from the page alone.
kwsim_add_test(test_protocol_hash SOURCES protocol_hash_test.cc LIBS kwsim_dds kwsim_sim kwsim_test_support PkgConfig::ZSTD TIMEOUT 240 SERIAL)
add_dependencies(test_protocol_hash kwsim-server)

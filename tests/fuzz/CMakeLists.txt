# Replays every committed fuzz seed (fuzz/corpus/<target>/) through the fuzz
# entry points in the normal build, so the ASan/UBSan suite run checks them too.
kwsim_add_test(test_fuzz_corpus
  SOURCES fuzz_corpus_test.cc
          ${PROJECT_SOURCE_DIR}/fuzz/fuzz_util.cc
          ${PROJECT_SOURCE_DIR}/fuzz/scenario_fuzz.cc
          ${PROJECT_SOURCE_DIR}/fuzz/volume_fuzz.cc
          ${PROJECT_SOURCE_DIR}/fuzz/validate_fuzz.cc
          ${PROJECT_SOURCE_DIR}/fuzz/mcap_fuzz.cc
          ${PROJECT_SOURCE_DIR}/fuzz/chunk_fuzz.cc
  LIBS kwsim_sim kwsim_volume kwsim_validate kwsim_dds kwsim_mcap
  TIMEOUT 60)
target_compile_definitions(test_fuzz_corpus PRIVATE KWSIM_FUZZ_NO_ENTRY)

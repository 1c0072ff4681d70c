# libFuzzer targets (issue 12): configured with KWSIM_FUZZ=ON by clang only
# (deploy/kwsim.sh fuzz makes build-fuzz/ with
# -fsanitize=fuzzer-no-link,address,undefined for everything compiled).
# The entry points live in <target>_fuzz.cc; tests/fuzz replays the committed
# corpus (fuzz/corpus/<target>/) through the same code in the normal build.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "KWSIM_FUZZ=ON needs clang (libFuzzer): configure with -DCMAKE_CXX_COMPILER=clang++")
endif()

add_library(kwsim_fuzz_util STATIC fuzz_util.cc)
target_include_directories(kwsim_fuzz_util PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(kwsim_fuzz_util PRIVATE kwsim_warnings)

# kwsim_add_fuzzer(target LIBS...): bin/kwsim-fuzz-<target> from <target>_fuzz.cc.
function(kwsim_add_fuzzer target)
  add_executable(kwsim-fuzz-${target} ${target}_fuzz.cc)
  target_link_libraries(kwsim-fuzz-${target} PRIVATE kwsim_fuzz_util ${ARGN} kwsim_warnings)
  target_link_options(kwsim-fuzz-${target} PRIVATE -fsanitize=fuzzer)
  add_dependencies(kwsim_fuzzers kwsim-fuzz-${target})
endfunction()

add_custom_target(kwsim_fuzzers)
kwsim_add_fuzzer(scenario kwsim_sim)
kwsim_add_fuzzer(volume kwsim_volume)
kwsim_add_fuzzer(validate kwsim_validate kwsim_dds)
kwsim_add_fuzzer(mcap kwsim_mcap)
kwsim_add_fuzzer(chunk kwsim_volume kwsim_dds)

# Writes the committed seeds with the project's own writers (see make_seeds.cc).
add_executable(kwsim-fuzz-make-seeds make_seeds.cc)
target_link_libraries(kwsim-fuzz-make-seeds PRIVATE kwsim_sim kwsim_volume kwsim_dds kwsim_mcap kwsim_warnings)

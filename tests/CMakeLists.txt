# Tests mirror the source tree: tests/common/dds tests common/dds, and so on.
include(GoogleTest)
add_subdirectory(support)

# kwsim_add_test(NAME SOURCES... LIBS ... [TIMEOUT s] [SERIAL]): one GoogleTest binary, its cases
# registered with ctest individually.
# One precompiled header for every test binary (GoogleTest, Eigen, JSON and
# the standard headers the tests use): parsing them was about a quarter of
# each test's compile time, twice per suite run (Release and ASan builds).
add_library(kwsim_test_pch OBJECT pch.cc)
target_link_libraries(kwsim_test_pch PRIVATE GTest::gtest Eigen3::Eigen nlohmann_json::nlohmann_json kwsim_warnings)
target_include_directories(kwsim_test_pch PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(kwsim_test_pch PRIVATE KWSIM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# The executables that reuse it compile with -fPIE; an object library would get -fPIC.
set_target_properties(kwsim_test_pch PROPERTIES POSITION_INDEPENDENT_CODE OFF)
target_compile_options(kwsim_test_pch PRIVATE -Wno-mismatched-new-delete -fPIE)
target_precompile_headers(kwsim_test_pch PRIVATE
  <gtest/gtest.h> <Eigen/Core> <Eigen/Geometry> <nlohmann/json.hpp>
  <algorithm> <array> <atomic> <chrono> <cmath> <cstdint> <cstdio> <cstring> <filesystem> <fstream>
  <functional> <map> <memory> <optional> <random> <set> <string> <thread> <vector>)

function(kwsim_add_test name)
  cmake_parse_arguments(T "SERIAL" "TIMEOUT" "SOURCES;LIBS;LABELS" ${ARGN})
  # The sanitizer pass runs `ctest -LE release-only`: there those binaries
  # are targets (for add_dependencies) but neither built nor registered.
  set(_skip FALSE)
  if(KWSIM_SANITIZE AND "release-only" IN_LIST T_LABELS)
    set(_skip TRUE)
    add_executable(${name} EXCLUDE_FROM_ALL ${T_SOURCES})
  else()
    add_executable(${name} ${T_SOURCES})
  endif()
  target_link_libraries(${name} PRIVATE ${T_LIBS} GTest::gtest GTest::gtest_main kwsim_warnings)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR})
  target_compile_definitions(${name} PRIVATE KWSIM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  # Allocation-counting tests replace operator new/delete with malloc/free;
  # GCC's inlining then reports a new/free "mismatch" that is by design.
  target_compile_options(${name} PRIVATE -Wno-mismatched-new-delete)
  target_precompile_headers(${name} REUSE_FROM kwsim_test_pch)
  if(NOT T_TIMEOUT)
    set(T_TIMEOUT 120)
  endif()
  set(_serial FALSE)
  if(T_SERIAL)
    set(_serial TRUE)  # spawns processes or measures time: keep the 2 cores to itself
  endif()
  set(_props TIMEOUT ${T_TIMEOUT} RUN_SERIAL ${_serial})
  if(T_LABELS)
    list(APPEND _props LABELS "${T_LABELS}")
  endif()
  if(NOT _skip)
    gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES ${_props})
  endif()
endfunction()

foreach(dir common/math common/rt common/config common/volume common/mesh common/dds common/validate common/io
            server/physics server/contact server/device server/sim server/app server/calibrate client interop docs faults lab fuzz)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt AND NOT "${dir}" IN_LIST KWSIM_SKIP)
    add_subdirectory(${dir})
  endif()
endforeach()

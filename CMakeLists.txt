cmake_minimum_required(VERSION 3.22)
project(kwsim VERSION 0.1.0 LANGUAGES C CXX)

# Release unless told otherwise: the servo targets are measured on optimised code.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

option(KWSIM_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(KWSIM_BUILD_TESTS "Build the test suite" ON)
option(KWSIM_BUILD_BENCH "Build the benchmarks" ON)
option(KWSIM_BUILD_INTEROP "Build the programs that check kwsim against other DDS stacks (interop/)" ON)
option(KWSIM_FUZZ "Build the libFuzzer targets in fuzz/ (clang; deploy/kwsim.sh fuzz)" OFF)
set(KWSIM_SKIP "" CACHE STRING "Component folders to leave out (developer use), e.g. server/contact;server/device")

# Our own code compiles warning-free; generated and third-party headers are
# included as SYSTEM so their warnings do not count.
add_library(kwsim_warnings INTERFACE)
target_compile_options(kwsim_warnings INTERFACE -Wall -Wextra -Werror)

if(KWSIM_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(Threads REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(CycloneDDS REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(ZSTD REQUIRED IMPORTED_TARGET libzstd)
find_package(Bullet REQUIRED)

# Bullet's config exports plain variables; wrap them in one imported target.
add_library(kwsim_bullet INTERFACE)
target_include_directories(kwsim_bullet SYSTEM INTERFACE ${BULLET_ROOT_DIR}/${BULLET_INCLUDE_DIR})
target_link_directories(kwsim_bullet INTERFACE ${BULLET_ROOT_DIR}/${BULLET_LIBRARY_DIRS})
target_link_libraries(kwsim_bullet INTERFACE ${BULLET_LIBRARIES})

if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/idl/CMakeLists.txt)
  add_subdirectory(idl)
endif()
add_subdirectory(common)
add_subdirectory(server)
add_subdirectory(client)
if(KWSIM_BUILD_INTEROP)
  add_subdirectory(interop)
endif()

if(KWSIM_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
if(KWSIM_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(KWSIM_FUZZ)
  add_subdirectory(fuzz)
endif()

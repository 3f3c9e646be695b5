cmake_minimum_required(VERSION 3.25)
project(motion_search VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
endif()

option(MS_BUILD_TESTS "Build the tests" ON)
option(MS_BUILD_BENCH "Build the benchmarks" ON)
option(MS_FUZZ "Build only the libFuzzer targets (needs clang)" OFF)
option(MS_SANITIZE "Build with ASan and UBSan" OFF)
option(MS_THREAD_SAFETY "Check absl's lock annotations (ABSL_GUARDED_BY and friends) as errors (needs clang)" OFF)

if(MS_SANITIZE OR MS_FUZZ)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()
if(MS_FUZZ)
  # Coverage instrumentation for the library too, not just the fuzz entry points.
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()
add_compile_options(-Wall -Wextra)
if(MS_THREAD_SAFETY)
  # gcc ignores the annotations; clang's analysis checks each guarded member is
  # touched only with its mutex held (tools/test.sh runs this leg).
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "MS_THREAD_SAFETY needs clang (configure with CXX=clang++)")
  endif()
  add_compile_options(-Wthread-safety -Werror=thread-safety)
endif()

find_package(absl CONFIG REQUIRED)
find_package(Eigen3 3.4 CONFIG REQUIRED NO_MODULE)
find_package(Threads REQUIRED)
find_package(flann CONFIG REQUIRED)
find_package(nlohmann_json 3 CONFIG REQUIRED)

if(MS_BUILD_TESTS AND NOT MS_FUZZ)
  find_package(GTest CONFIG REQUIRED)
  enable_testing()
  include(GoogleTest)
endif()

if(MS_BUILD_TESTS AND NOT MS_FUZZ)
  add_library(ms_test_support STATIC tests/support/test_support.cc)
  target_include_directories(ms_test_support PUBLIC ${PROJECT_SOURCE_DIR})
  target_compile_definitions(ms_test_support PRIVATE MS_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  target_link_libraries(ms_test_support PUBLIC GTest::gtest motionsearch_core)
endif()

# Unit tests live beside the code they test; each is one gtest binary.
function(ms_add_test name)
  if(NOT MS_BUILD_TESTS OR MS_FUZZ)
    return()
  endif()
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE motionsearch_common ms_test_support GTest::gmock GTest::gtest_main)
  gtest_discover_tests(${name} TEST_PREFIX "${name}." DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 30)
endfunction()

add_subdirectory(common)

if(MS_FUZZ)
  # The wire decoders' target needs the generated protocol too.
  find_package(Protobuf REQUIRED)
  find_package(gRPC CONFIG REQUIRED)
  add_subdirectory(proto)
  add_subdirectory(tests/fuzz)
  return()
endif()

# The gRPC cluster: wire protocol, serving helpers, the two servers. Found
# here, after the fuzz build returned, so that common/ never depends on them.
find_package(Protobuf REQUIRED)
find_package(gRPC CONFIG REQUIRED)
add_subdirectory(proto)
add_subdirectory(rpc)
add_subdirectory(shard)
add_subdirectory(coordinator)

add_subdirectory(cli)
add_subdirectory(tools)
add_subdirectory(web)

if(MS_BUILD_TESTS)
  add_subdirectory(tests)
endif()
if(MS_BUILD_BENCH)
  find_package(benchmark CONFIG REQUIRED)
  add_subdirectory(bench)
endif()

cmake_minimum_required(VERSION 3.25)
project(toile VERSION 0.1.0 DESCRIPTION "Digitisation and real-time rendering of paintings with their relief"
        LANGUAGES CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 23)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
# Every module is a shared library linked with --no-undefined: a module that uses another
# without declaring the dependency fails to link, not only to compile.
set(BUILD_SHARED_LIBS ON)
set(CMAKE_SHARED_LINKER_FLAGS "${CMAKE_SHARED_LINKER_FLAGS} -Wl,--no-undefined")

option(TOILE_BUILD_TESTS "Build the test suite" ON)
option(TOILE_BUILD_BENCH "Build the benchmarks" ON)

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(GNUInstallDirs)
# Installed programs find the installed libraries beside them (make install).
set(CMAKE_INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")
include(ToileHelpers)
include(ToileDependencies)

enable_testing()

add_subdirectory(core)
add_subdirectory(drivers)
add_subdirectory(sim)
add_subdirectory(processing)
add_subdirectory(calibration)
add_subdirectory(render)
add_subdirectory(daemon)
if(TOILE_BUILD_TESTS)
  add_subdirectory(tests)
endif()
if(TOILE_BUILD_BENCH)
  add_subdirectory(bench)
endif()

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
# make fuzz: the fuzz targets linked with libFuzzer, everything built with clang's ASan + UBSan.
# Without it the targets are built with a driver that replays their corpora (CTest's fuzz/).
option(TOILE_FUZZ "Build the fuzz targets with libFuzzer (clang)" OFF)
# make sanitize (address: ASan + UBSan) and make tsan (thread): everything built with it,
# stopping at the first report.
set(TOILE_SANITIZE "" CACHE STRING "Sanitizers to build with: address, thread or empty")
set(sanitize_flags "")
if(TOILE_FUZZ OR TOILE_SANITIZE STREQUAL "address")
  set(sanitize_flags -fsanitize=address,undefined -fno-sanitize-recover=all)
elseif(TOILE_SANITIZE STREQUAL "thread")
  set(sanitize_flags -fsanitize=thread)
elseif(TOILE_SANITIZE)
  message(FATAL_ERROR "TOILE_SANITIZE='${TOILE_SANITIZE}': address, thread or empty")
endif()
# Instrumented numerical code runs four to five times slower (a lens test: 90 s, 420 s under
# ASan): a sanitised build's tests get eight times as long.
set(TOILE_TEST_TIMEOUT_SCALE 1)
if(sanitize_flags)
  set(TOILE_TEST_TIMEOUT_SCALE 8)
  add_compile_definitions(TOILE_SANITIZED=1)  # the tests that preload a shim skip themselves
  add_compile_options(${sanitize_flags} -fno-omit-frame-pointer)
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    # GCC 12's flow analysis of the instrumented code reports libstdc++'s own std::function
    # members (inside std::regex) as maybe uninitialised: a false positive, only sanitised.
    add_compile_options(-Wno-maybe-uninitialized)
  endif()
  add_link_options(${sanitize_flags})
  # --no-undefined cannot see the sanitizers' runtime from a shared library.
  string(REPLACE "-Wl,--no-undefined" "" CMAKE_SHARED_LINKER_FLAGS "${CMAKE_SHARED_LINKER_FLAGS}")
endif()
if(TOILE_FUZZ)
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()
if(CMAKE_CXX_COMPILER_ID STREQUAL "Clang" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 17)
  # libstdc++ 12 declares std::expected only where __cpp_concepts says P2493 (conditionally
  # trivial special members), which clang 16 implements but does not announce.
  add_compile_options(-Wno-builtin-macro-redefined -U__cpp_concepts -D__cpp_concepts=202002L)
endif()

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(GNUInstallDirs)
# Installed programs find the installed libraries beside them (make install).
set(CMAKE_INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")
include(ToileHelpers)
include(ToileDependencies)

enable_testing()

add_subdirectory(core)
add_subdirectory(drivers)
add_subdirectory(processing)
add_subdirectory(acquisition)
add_subdirectory(sim)
add_subdirectory(calibration)
add_subdirectory(render)
add_subdirectory(daemon)
if(TOILE_BUILD_TESTS)
  add_subdirectory(tests)
endif()
if(TOILE_BUILD_BENCH)
  add_subdirectory(bench)
endif()

# Helpers that give every module the same shape: one library target per module, named
# toile_<module> with the alias toile::<module>, public headers under <module>/include/toile/<module>/.

# Warnings are errors in the builds that CI and developers make (gcc); the clang builds of make
# fuzz show them without stopping (clang warns of things gcc does not).
option(TOILE_WERROR "Treat warnings as errors" ON)
set(TOILE_WARNINGS -Wall -Wextra -Wshadow -Wnon-virtual-dtor)
if(TOILE_WERROR)
  list(APPEND TOILE_WARNINGS -Werror)
endif()

function(toile_warnings target)
  target_compile_options(${target} PRIVATE ${TOILE_WARNINGS})
endfunction()

# toile_add_library(<module> SOURCES ... [PUBLIC_LIBS ...] [PRIVATE_LIBS ...])
function(toile_add_library module)
  cmake_parse_arguments(ARG "" "" "SOURCES;PUBLIC_LIBS;PRIVATE_LIBS" ${ARGN})
  set(target toile_${module})
  add_library(${target} ${ARG_SOURCES})
  add_library(toile::${module} ALIAS ${target})
  target_include_directories(${target} PUBLIC
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>)
  target_link_libraries(${target} PUBLIC ${ARG_PUBLIC_LIBS} PRIVATE ${ARG_PRIVATE_LIBS})
  set_target_properties(${target} PROPERTIES OUTPUT_NAME toile_${module}
                        VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR})
  toile_warnings(${target})
  install(TARGETS ${target} LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
endfunction()

# toile_add_test(<module> SOURCES ... [LIBS ...] [LABELS ...] [TIMEOUT s] [RESOURCE_LOCK name]
#                [EXCLUDE gtest-pattern] [SERIAL gtest-pattern])
# One GoogleTest executable per module; each test case becomes a CTest test named <module>/<Suite>.<Case>.
# RESOURCE_LOCK: the module's tests hold a shared resource (a fixed port) and never run two at once.
# EXCLUDE: test cases left out of discovery (those the module's CMakeLists runs its own way).
# TIMEOUT: seconds (300 unless given), times TOILE_TEST_TIMEOUT_SCALE in a sanitised build.
# SERIAL: test cases that run with no other test beside them (timings: a ratio measured while
# another test loads both cores is the other test's figure).
function(toile_add_test module)
  cmake_parse_arguments(ARG "" "TIMEOUT;RESOURCE_LOCK;EXCLUDE;SERIAL" "SOURCES;LIBS;LABELS" ${ARGN})
  set(left_out "${ARG_EXCLUDE}")
  if(ARG_SERIAL)
    list(APPEND left_out "${ARG_SERIAL}")
  endif()
  set(filter "")
  if(left_out)
    list(JOIN left_out ":" left_out)
    set(filter TEST_FILTER "-${left_out}")
  endif()
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 300)
  endif()
  math(EXPR ARG_TIMEOUT "${ARG_TIMEOUT} * ${TOILE_TEST_TIMEOUT_SCALE}")
  set(target toile_${module}_tests)
  add_executable(${target} ${ARG_SOURCES})
  target_link_libraries(${target} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gmock GTest::gtest_main)
  target_compile_definitions(${target} PRIVATE
    TOILE_SOURCE_DIR="${PROJECT_SOURCE_DIR}" TOILE_BINARY_DIR="${PROJECT_BINARY_DIR}")
  toile_warnings(${target})
  gtest_discover_tests(${target}
    TEST_PREFIX "${module}/"
    ${filter}
    DISCOVERY_TIMEOUT 120
    PROPERTIES TIMEOUT ${ARG_TIMEOUT} SKIP_RETURN_CODE 77 LABELS "${module};${ARG_LABELS}"
               RESOURCE_LOCK "${ARG_RESOURCE_LOCK}")
  if(ARG_SERIAL)
    gtest_discover_tests(${target}
      TEST_PREFIX "${module}/"
      TEST_FILTER "${ARG_SERIAL}"
      DISCOVERY_TIMEOUT 120
      PROPERTIES TIMEOUT ${ARG_TIMEOUT} SKIP_RETURN_CODE 77 LABELS "${module};${ARG_LABELS}"
                 RUN_SERIAL TRUE)
  endif()
endfunction()

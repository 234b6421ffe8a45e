# Layering: a module that uses another without declaring the dependency must fail to build.
# Each probe is a target left out of `all`; the test builds it and checks the outcome and message.

# A module that does not depend on drivers cannot include its headers...
add_executable(probe_core_includes_drivers EXCLUDE_FROM_ALL probes/include_drivers.cc)
target_link_libraries(probe_core_includes_drivers PRIVATE toile::core)
# ...while the same source builds where the dependency is declared (the probe itself is sound).
add_executable(probe_drivers_includes_drivers EXCLUDE_FROM_ALL probes/include_drivers.cc)
target_link_libraries(probe_drivers_includes_drivers PRIVATE toile::drivers)
# A module library that calls into drivers without linking it fails to link (--no-undefined).
add_library(probe_core_calls_drivers SHARED EXCLUDE_FROM_ALL probes/call_drivers.cc)
target_link_libraries(probe_core_calls_drivers PRIVATE toile::core)
add_library(probe_drivers_calls_drivers SHARED EXCLUDE_FROM_ALL probes/call_drivers.cc)
target_link_libraries(probe_drivers_calls_drivers PRIVATE toile::drivers)

function(toile_layering_test name target expect pattern)
  add_test(NAME build/${name}
           COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${PROJECT_BINARY_DIR} -DTARGET=${target} -DEXPECT=${expect}
                   "-DPATTERN=${pattern}" -P ${CMAKE_CURRENT_SOURCE_DIR}/build_probe.cmake)
  set_tests_properties(build/${name} PROPERTIES LABELS build RUN_SERIAL TRUE TIMEOUT 300)
endfunction()
toile_layering_test(core_cannot_include_drivers probe_core_includes_drivers fail "toile/drivers/camera.h")
toile_layering_test(drivers_can_include_drivers probe_drivers_includes_drivers pass "")
toile_layering_test(undeclared_dependency_fails_to_link probe_core_calls_drivers fail "undefined reference")
if(sanitize_flags)
  # A sanitised build links shared libraries without --no-undefined (the runtime is the
  # program's), so an undeclared dependency links there: the unsanitised build checks it.
  set_tests_properties(build/undeclared_dependency_fails_to_link PROPERTIES DISABLED TRUE)
endif()
toile_layering_test(declared_dependency_links probe_drivers_calls_drivers pass "")

# The systemd unit as make install writes it, checked by systemd itself (its ExecStart pointed at
# the built toiled, which is where the check looks for it).
add_test(NAME build/systemd_unit_verifies
         COMMAND sh -c "command -v systemd-analyze >/dev/null || exit 77; d=$(mktemp -d) && sed \"s|^ExecStart=[^ ]*|ExecStart=$<TARGET_FILE:toiled>|\" ${PROJECT_BINARY_DIR}/daemon/toiled.service > $d/toiled.service && systemd-analyze verify $d/toiled.service; r=$?; rm -rf $d; exit $r")
set_tests_properties(build/systemd_unit_verifies PROPERTIES LABELS build SKIP_RETURN_CODE 77 TIMEOUT 60)

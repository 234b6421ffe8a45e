# toiled and the toile CLI (issues 10, 11): the only module that sees every other.
toile_add_library(daemon
  SOURCES
    src/api.cc
    src/api_metrics.cc
    src/api_routes.cc
    src/api_token.cc
    src/config.cc
    src/events.cc
    src/http_server.cc
    src/jobs.cc
    src/notify.cc
    src/operator.cc
    src/processing.cc
    src/reconnecting.cc
    src/service.cc
    src/session.cc
    src/sim_truth.cc
    src/stages.cc
  PUBLIC_LIBS
    toile::core toile::drivers toile::acquisition toile::sim toile::processing toile::calibration toile::render)
# cpp-httplib is the client's (toile's commands, the tests); the daemon serves with its own
# server (src/http_server.cc), whose limits hold before authentication.
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET GLOBAL cpp-httplib)
target_compile_definitions(toile_daemon PRIVATE TOILE_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                           TOILE_INSTALL_DATADIR="${CMAKE_INSTALL_PREFIX}/share/toile")

# The toile command-line tool: offline commands now, client commands with the daemon.
add_executable(toile cli/main.cc cli/client_commands.cc cli/demo_command.cc cli/demo_calibration.cc cli/demo_renders.cc cli/calibrate_command.cc cli/compare_command.cc cli/decode_command.cc cli/reflectance_commands.cc cli/render_commands.cc cli/heightfield_command.cc cli/localise_command.cc cli/verify_command.cc cli/sim_commands.cc cli/preflight.cc)
target_link_libraries(toile PRIVATE toile::daemon CLI11::CLI11 PkgConfig::HTTPLIB opencv_imgproc)
toile_warnings(toile)

add_executable(toiled toiled/main.cc)
target_link_libraries(toiled PRIVATE toile::daemon CLI11::CLI11)
toile_warnings(toiled)

install(TARGETS toile toiled RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
# The service (docs/daemon.md): a Type=notify unit whose ExecStart names the installed toiled.
configure_file(${PROJECT_SOURCE_DIR}/etc/systemd/toiled.service.in
               ${CMAKE_CURRENT_BINARY_DIR}/toiled.service @ONLY)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/toiled.service DESTINATION lib/systemd/system)
install(FILES ${PROJECT_SOURCE_DIR}/etc/udev/70-toile.rules DESTINATION lib/udev/rules.d)
install(FILES ${PROJECT_SOURCE_DIR}/etc/arm-registers.yaml DESTINATION share/toile)
# The operator's dashboard, served by toiled --storage at / (docs/api.md).
install(DIRECTORY ${PROJECT_SOURCE_DIR}/daemon/web/ DESTINATION share/toile/web)
install(DIRECTORY ${PROJECT_SOURCE_DIR}/docs/ DESTINATION ${CMAKE_INSTALL_DOCDIR})
install(FILES ${PROJECT_SOURCE_DIR}/etc/toile-sim.yaml ${PROJECT_SOURCE_DIR}/etc/sim-rig.yaml
        DESTINATION share/toile)

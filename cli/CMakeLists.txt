# cli: the `evtelem` command, its subcommands, their text/JSON output and the plots.
# Uses fleet, pipeline, replay and formats (and below); nothing includes cli/ but cli itself.
# Everything but main.c is a library, so that tests can link the subcommands.
add_library(evtelem_cli STATIC
  args.c opts.c cmd_collect.c cmd_decode.c cmd_export.c cmd_fit.c cmd_ingest.c cmd_push.c
  cmd_report.c cmd_residual.c cmd_sim.c cmd_synth.c plot.c report.c report_sim.c)
target_include_directories(evtelem_cli PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(evtelem_cli PUBLIC evtelem_fleet evtelem_pipeline evtelem_replay)
# The reports' template (dashboard/CMakeLists.txt) compiled in: a report needs no install path.
# Without node_modules there is none, and `evtelem report` says so when run.
if(EVTELEM_DASHBOARD)
  embed_files(${CMAKE_CURRENT_BINARY_DIR}/embed_report.c report ${EVTELEM_REPORT_SHELL})
  target_sources(evtelem_cli PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/embed_report.c)
  target_compile_definitions(evtelem_cli PRIVATE EVTELEM_HAVE_REPORT=1)
endif()

add_executable(evtelem main.c)
target_link_libraries(evtelem PRIVATE evtelem_cli)
set_target_properties(evtelem PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
target_compile_definitions(evtelem PRIVATE EVTELEM_VERSION="${PROJECT_VERSION}")
include(GNUInstallDirs)
install(TARGETS evtelem RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(FILES ${PROJECT_SOURCE_DIR}/docs/man/evtelem.1 DESTINATION ${CMAKE_INSTALL_MANDIR}/man1)
# The fleet's broker configurations (docs/fleet.md), as examples beside mosquitto's own (the
# central computer copies the central one to a .conf name; `evtelem-fleet add-car` fills in a
# car's copy of the bridge's), the central broker's ACL, and evtelem-fleet, which makes the
# fleet's certificates and users. The files in the source name the Debian package's paths
# (/etc/mosquitto/...): written here with this install's.
set(fleet_etc ${CMAKE_INSTALL_FULL_SYSCONFDIR}/mosquitto)
foreach(f evtelem-bridge.conf evtelem-central.conf evtelem-fleet)
  file(READ ${PROJECT_SOURCE_DIR}/systemd/${f} text)
  string(REPLACE "/etc/mosquitto/" "${fleet_etc}/" text "${text}")
  file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/${f}.tmp "${text}")
  configure_file(${CMAKE_CURRENT_BINARY_DIR}/${f}.tmp ${CMAKE_CURRENT_BINARY_DIR}/${f} COPYONLY)
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/systemd/${f})
endforeach()
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/evtelem-bridge.conf
        DESTINATION ${fleet_etc}/conf.d RENAME evtelem-bridge.conf.example)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/evtelem-central.conf
        DESTINATION ${fleet_etc}/conf.d RENAME evtelem-central.conf.example)
install(FILES ${PROJECT_SOURCE_DIR}/systemd/evtelem-central.acl DESTINATION ${fleet_etc}/conf.d)
install(PROGRAMS ${CMAKE_CURRENT_BINARY_DIR}/evtelem-fleet DESTINATION ${CMAKE_INSTALL_SBINDIR})
set(EVTELEM_FLEET_CONFFILES "${fleet_etc}/conf.d/evtelem-central.acl\n" PARENT_SCOPE)

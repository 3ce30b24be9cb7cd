# daemon: the only code that does I/O. The evtelem command line tool and the evtelemd daemon.
file(GLOB vehicle_presets ${PROJECT_SOURCE_DIR}/data/vehicles/*.ini)
file(GLOB motor_presets   ${PROJECT_SOURCE_DIR}/data/motors/*.ini)
file(GLOB pack_presets    ${PROJECT_SOURCE_DIR}/data/packs/*.ini)
file(GLOB cycle_files     ${PROJECT_SOURCE_DIR}/data/cycles/*.csv)
file(GLOB schema_sql      ${PROJECT_SOURCE_DIR}/schema/*.sql)
list(SORT schema_sql) # applied in this order: 001_, 002_, ...
file(GLOB dbc_defaults    ${PROJECT_SOURCE_DIR}/decoders/dbc/*.dbc ${PROJECT_SOURCE_DIR}/decoders/dbc/*.map)
embed_files(${CMAKE_CURRENT_BINARY_DIR}/embed_vehicles.c vehicles ${vehicle_presets})
embed_files(${CMAKE_CURRENT_BINARY_DIR}/embed_motors.c motors ${motor_presets})
embed_files(${CMAKE_CURRENT_BINARY_DIR}/embed_packs.c packs ${pack_presets})
embed_files(${CMAKE_CURRENT_BINARY_DIR}/embed_cycles.c cycles ${cycle_files})
embed_files(${CMAKE_CURRENT_BINARY_DIR}/embed_schema.c schema ${schema_sql})
embed_files(${CMAKE_CURRENT_BINARY_DIR}/embed_dbc.c dbc ${dbc_defaults})

# Everything but main.c, so that tests can link the daemon's code.
add_library(evtelem_cli STATIC
  fileio.c ini.c presets.c profile.c route.c cmd_sim.c cmd_decode.c cmd_residual.c cmd_synth.c cmd_fit.c plot.c output.c store.c align.c ingest.c pipeline.c feed.c cmd_ingest.c synth_bundle.c export.c cmd_export.c publish.c cmd_replay.c residual_in.c src_file.c nmea_out.c obdpoll.c
  ${CMAKE_CURRENT_BINARY_DIR}/embed_vehicles.c
  ${CMAKE_CURRENT_BINARY_DIR}/embed_motors.c
  ${CMAKE_CURRENT_BINARY_DIR}/embed_packs.c
  ${CMAKE_CURRENT_BINARY_DIR}/embed_cycles.c
  ${CMAKE_CURRENT_BINARY_DIR}/embed_schema.c
  ${CMAKE_CURRENT_BINARY_DIR}/embed_dbc.c)
target_include_directories(evtelem_cli PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
pkg_check_modules(SQLITE REQUIRED IMPORTED_TARGET sqlite3)
# libxlsxwriter (BSD-2): the thesis's Excel "Output Results" workbook, rather than our own zip+XML
pkg_check_modules(XLSXWRITER REQUIRED IMPORTED_TARGET xlsxwriter)
pkg_check_modules(MOSQUITTO REQUIRED IMPORTED_TARGET libmosquitto)
target_link_libraries(evtelem_cli PUBLIC evtelem_model evtelem_decoders PkgConfig::SQLITE PkgConfig::XLSXWRITER PkgConfig::MOSQUITTO m)

add_executable(evtelem main.c)
target_link_libraries(evtelem PRIVATE evtelem_cli)
set_target_properties(evtelem PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
install(TARGETS evtelem RUNTIME DESTINATION bin)
target_compile_definitions(evtelem PRIVATE EVTELEM_VERSION="${PROJECT_VERSION}")

# evtelemd: the live daemon (SocketCAN, gpsd through libgps, serial), sharing the pipeline.
pkg_check_modules(LIBGPS REQUIRED IMPORTED_TARGET libgps)
add_library(evtelemd_core STATIC dconf.c notify.c record.c src_can.c src_gpsd.c src_serial.c)
target_link_libraries(evtelemd_core PUBLIC evtelem_cli PkgConfig::LIBGPS)
add_executable(evtelemd evtelemd.c)
target_link_libraries(evtelemd PRIVATE evtelemd_core)
set_target_properties(evtelemd PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
include(GNUInstallDirs)
target_compile_definitions(evtelemd PRIVATE
  EVTELEMD_CONF="${CMAKE_INSTALL_FULL_SYSCONFDIR}/evtelem/evtelemd.conf")
install(TARGETS evtelemd RUNTIME DESTINATION ${CMAKE_INSTALL_SBINDIR})
configure_file(${PROJECT_SOURCE_DIR}/systemd/evtelemd.service.in
               ${CMAKE_CURRENT_BINARY_DIR}/evtelemd.service @ONLY)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/evtelemd.service
              ${PROJECT_SOURCE_DIR}/systemd/evtelem-vcan.service
        DESTINATION lib/systemd/system)
install(FILES ${PROJECT_SOURCE_DIR}/systemd/80-can0.network
        DESTINATION ${CMAKE_INSTALL_DOCDIR}/examples)
install(FILES ${PROJECT_SOURCE_DIR}/data/evtelemd.conf
        DESTINATION ${CMAKE_INSTALL_FULL_SYSCONFDIR}/evtelem)
# the configuration is a conffile: an upgrade keeps the user's edits
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/conffiles "${CMAKE_INSTALL_FULL_SYSCONFDIR}/evtelem/evtelemd.conf\n")
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA ${CMAKE_CURRENT_BINARY_DIR}/conffiles PARENT_SCOPE)
install(FILES ${dbc_defaults} DESTINATION ${CMAKE_INSTALL_DATADIR}/evtelem/dbc)
install(FILES ${PROJECT_SOURCE_DIR}/docs/man/evtelem.1 DESTINATION ${CMAKE_INSTALL_MANDIR}/man1)
install(FILES ${PROJECT_SOURCE_DIR}/docs/man/evtelemd.conf.5 DESTINATION ${CMAKE_INSTALL_MANDIR}/man5)
install(FILES ${PROJECT_SOURCE_DIR}/docs/man/evtelemd.8 DESTINATION ${CMAKE_INSTALL_MANDIR}/man8)
file(GLOB doc_pages ${PROJECT_SOURCE_DIR}/docs/*.md)
install(FILES ${doc_pages} ${PROJECT_SOURCE_DIR}/README.md DESTINATION ${CMAKE_INSTALL_DOCDIR})

# daemon: evtelemd only: its configuration, the live sources (SocketCAN, gpsd, serial),
# systemd notify and recording. Uses pipeline and replay (and below); nothing includes daemon/.
pkg_check_modules(LIBGPS REQUIRED IMPORTED_TARGET libgps)
add_library(evtelemd_core STATIC dconf.c notify.c record.c sources.c src_can.c src_gpsd.c
            src_serial.c)
target_include_directories(evtelemd_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(evtelemd_core PUBLIC evtelem_pipeline evtelem_replay PkgConfig::LIBGPS)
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
install(FILES ${PROJECT_SOURCE_DIR}/docs/man/evtelemd.conf.5 DESTINATION ${CMAKE_INSTALL_MANDIR}/man5)
install(FILES ${PROJECT_SOURCE_DIR}/docs/man/evtelemd.8 DESTINATION ${CMAKE_INSTALL_MANDIR}/man8)
file(GLOB doc_pages ${PROJECT_SOURCE_DIR}/docs/*.md)
install(FILES ${doc_pages} ${PROJECT_SOURCE_DIR}/README.md DESTINATION ${CMAKE_INSTALL_DOCDIR})

# Unit tests: cmocka under ctest. Each test_<name>.c becomes one executable and one test.
set(EVTELEM_TEST_DATA ${CMAKE_CURRENT_SOURCE_DIR}/data)
function(evtelem_test name)
  add_executable(${name} unit/${name}.c)
  target_link_libraries(${name} PRIVATE evtelem_cli PkgConfig::CMOCKA m)
  target_compile_definitions(${name} PRIVATE TEST_DATA_DIR="${EVTELEM_TEST_DATA}"
                             SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  add_test(NAME ${name} COMMAND ${name})
endfunction()

file(GLOB unit_tests RELATIVE ${CMAKE_CURRENT_SOURCE_DIR}/unit ${CMAKE_CURRENT_SOURCE_DIR}/unit/test_*.c)
foreach(t IN LISTS unit_tests)
  get_filename_component(n ${t} NAME_WE)
  evtelem_test(${n})
endforeach()

# Command-line behaviour: exit codes and messages of the real binary.
add_test(NAME cli COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_cli.sh $<TARGET_FILE:evtelem>
         ${CMAKE_CURRENT_SOURCE_DIR}/data)

# Decoder tests and fuzz regression live in their own folders (issue 3).
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/decoders/CMakeLists.txt)
  add_subdirectory(decoders)
endif()

# Tests labelled slow (the real servers and UML, minutes each) run last in CI: `ctest -LE slow`
# first, `ctest -L slow` after everything else.

# A real mosquitto broker on a free loopback port, stopped for 30 s mid-replay (about 65 s).
add_test(NAME mqtt_broker_outage COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/integration/test_mqtt.sh
         $<TARGET_FILE:evtelem> ${PROJECT_SOURCE_DIR})
set_tests_properties(mqtt_broker_outage PROPERTIES TIMEOUT 300 SKIP_RETURN_CODE 77 LABELS slow)

# systemd-analyze verify on the units.
add_test(NAME systemd_verify COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/systemd/verify.sh
         ${PROJECT_SOURCE_DIR} ${CMAKE_BINARY_DIR})
set_tests_properties(systemd_verify PROPERTIES SKIP_RETURN_CODE 77)

# evtelemd on the host without CAN (gpsd and serial through ptys, a private broker; ~25 s):
# in both builds, so the daemon's loop and sources also run under ASan and UBSan.
add_test(NAME daemon_host COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/integration/test_daemon_host.sh
         ${CMAKE_BINARY_DIR} ${PROJECT_SOURCE_DIR})
set_tests_properties(daemon_host PROPERTIES TIMEOUT 120 SKIP_RETURN_CODE 77)

# The UML tests (about 3 and 4 min) run in the plain build only: the sanitizer build runs the
# daemon on the host (daemon_host) instead, and CI time stays under its limit.
if(NOT ENABLE_SANITIZERS)
  # The live daemon on a real kernel: User-Mode Linux with vcan0, mosquitto, gpsd on a pty,
  # evtelemd and evtelem replay; the archive must match an offline ingest (about 3 min).
  # Skipped (77, with a loud message) only where UML cannot start.
  add_test(NAME live_uml COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/integration/test_live_uml.sh
           ${CMAKE_BINARY_DIR})
  set_tests_properties(live_uml PROPERTIES TIMEOUT 900 SKIP_RETURN_CODE 77 LABELS slow)

  # The faults of a car against the running daemon, in UML (about 4 min; see the script).
  add_test(NAME faults_uml COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/integration/test_faults_uml.sh
           ${CMAKE_BINARY_DIR} ${CMAKE_CURRENT_SOURCE_DIR})
  set_tests_properties(faults_uml PROPERTIES TIMEOUT 1200 SKIP_RETURN_CODE 77 LABELS slow)

  # The OBD-II poller against a simulated ECU on vcan0, in UML (about 100 s; see the script).
  add_test(NAME obd_uml COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/integration/test_obd_uml.sh
           ${CMAKE_BINARY_DIR} ${CMAKE_CURRENT_SOURCE_DIR})
  set_tests_properties(obd_uml PROPERTIES TIMEOUT 600 SKIP_RETURN_CODE 77 LABELS slow)
endif()

# The man pages format cleanly and name every configuration key, command and option.
add_test(NAME man_pages COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/man/check.sh ${PROJECT_SOURCE_DIR}
         ${CMAKE_BINARY_DIR})
set_tests_properties(man_pages PROPERTIES SKIP_RETURN_CODE 77)

# The .deb that CPack makes of this build.
add_test(NAME package_deb COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/package/deb.sh ${CMAKE_BINARY_DIR})
set_tests_properties(package_deb PROPERTIES TIMEOUT 300 SKIP_RETURN_CODE 77)

# Under qemu-user (the Raspberry Pi cross builds, .ci/cross) the full-disk test cannot run.
if(CMAKE_CROSSCOMPILING)
  set_tests_properties(test_store PROPERTIES ENVIRONMENT EVTELEM_EMULATED=1)
endif()

# The folder rule (includes point down, no folder over 25 C files): tests/layout/check.sh.
add_test(NAME layout COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/layout/check.sh ${PROJECT_SOURCE_DIR})

# evtelemd's configuration table (daemon/dconf.c, included by the test).
add_executable(test_dconf daemon/test_dconf.c)
target_include_directories(test_dconf PRIVATE ${PROJECT_SOURCE_DIR}/daemon)
target_link_libraries(test_dconf PRIVATE evtelem_pipeline PkgConfig::CMOCKA m)
add_test(NAME test_dconf COMMAND test_dconf)

# evtelemd's error paths on the host (a broker refusing it, a source epoll cannot watch, a bad
# topic root; about 15 s), in both builds.
add_test(NAME daemon_faults COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/integration/test_daemon_faults.sh
         ${CMAKE_BINARY_DIR})
set_tests_properties(daemon_faults PROPERTIES TIMEOUT 120 SKIP_RETURN_CODE 77)

# The loop of issue 13 through the binary: drive tables, several drives, archive sessions with
# a measured wind (about 35 s; drives from tests/cli/make_drive.py, an independent simulation).
add_test(NAME cli_loop COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_loop.sh $<TARGET_FILE:evtelem>
         ${CMAKE_CURRENT_SOURCE_DIR}/data)
set_tests_properties(cli_loop PROPERTIES TIMEOUT 300)

# The loop's conditions, bounds, intervals, SOC yardstick and column map (issue 21; about
# 30 s, most of it the Python generator's 70 drives).
add_test(NAME cli_loop_conditions COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_loop_conditions.sh
         $<TARGET_FILE:evtelem> ${CMAKE_CURRENT_SOURCE_DIR}/data)
set_tests_properties(cli_loop_conditions PROPERTIES TIMEOUT 300)

# The loop on a real car: tests/data/gecr (a Tesla Model 3's road drives and dyno tests, MIT;
# about 5 s).
add_test(NAME cli_realdata COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_realdata.sh
         $<TARGET_FILE:evtelem> ${CMAKE_CURRENT_SOURCE_DIR}/data)
set_tests_properties(cli_realdata PROPERTIES TIMEOUT 300)

# The browser side (issue 11), plain build only: a real Chromium (Debian's chromium driven by
# npm playwright-core) against the dashboard served by a private mosquitto with the shipped
# configuration (about 2 min), and against the reports with the network refused (about 15 s).
# Skipped (77, loudly) without chromium, node, node_modules or a built dashboard.
if(NOT ENABLE_SANITIZERS)
  add_test(NAME browser_dashboard COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/browser/run.sh dashboard.mjs
           ${CMAKE_BINARY_DIR} ${PROJECT_SOURCE_DIR})
  set_tests_properties(browser_dashboard PROPERTIES TIMEOUT 400 SKIP_RETURN_CODE 77 LABELS slow)
  add_test(NAME browser_report COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/browser/run.sh report.mjs
           ${CMAKE_BINARY_DIR} ${PROJECT_SOURCE_DIR})
  set_tests_properties(browser_report PROPERTIES TIMEOUT 200 SKIP_RETURN_CODE 77)
  # the README's main command (replay/demo.sh --watch) shows the drive at its URL (about 25 s)
  add_test(NAME browser_demo COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/browser/run.sh demo.mjs
           ${CMAKE_BINARY_DIR} ${PROJECT_SOURCE_DIR})
  set_tests_properties(browser_demo PROPERTIES TIMEOUT 200 SKIP_RETURN_CODE 77)
endif()
# evtelem report and sim --report on the command line: usage errors, bad input, no partial file.
add_test(NAME cli_report COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_report.sh
         $<TARGET_FILE:evtelem> ${PROJECT_SOURCE_DIR})

# The fleet (issue 12): real PostgreSQL and mosquitto servers started privately, in the plain
# build only, with the shipped configurations (TLS, a user per car, the ACL: issue 24).
# test_collect (about 60 s): one car through the shipped bridge and central broker
# configurations, evtelem collect killed -9 mid-batch, evtelem push, residual --pg.
if(NOT ENABLE_SANITIZERS)
  add_test(NAME fleet_collect COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/fleet/test_collect.sh
           $<TARGET_FILE:evtelem> ${PROJECT_SOURCE_DIR})
  set_tests_properties(fleet_collect PROPERTIES TIMEOUT 300 SKIP_RETURN_CODE 77)
  # test_tls (issue 24, about 60 s): who the shipped configurations let in, with certificates
  # made by openssl for the run: anonymous clients, a car forging another, the dashboard and
  # collector users publishing, a wrong CA, a removed car; PostgreSQL over TLS.
  add_test(NAME fleet_tls COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/fleet/test_tls.sh
           $<TARGET_FILE:evtelem> ${PROJECT_SOURCE_DIR})
  set_tests_properties(fleet_tls PROPERTIES TIMEOUT 300 SKIP_RETURN_CODE 77)
  # test_fleet (about 5 min): 50 cars on 50 bridged brokers for 10 minutes of drive at 4x,
  # the central broker restarted, the collector killed -9, PostgreSQL stopped for 30 s;
  # exact accounting, then push back-fills every full-rate row.
  add_test(NAME fleet_50_cars COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/fleet/test_fleet.sh
           $<TARGET_FILE:evtelem> ${PROJECT_SOURCE_DIR})
  set_tests_properties(fleet_50_cars PROPERTIES TIMEOUT 900 SKIP_RETURN_CODE 77 LABELS slow)
endif()

# The collector's payload check and the messages' seq across a restart (cmocka; both builds,
# so also under ASan and UBSan).
add_executable(test_jsonscan fleet/test_jsonscan.c)
target_link_libraries(test_jsonscan PRIVATE evtelem_fleet PkgConfig::CMOCKA m)
add_executable(test_seq fleet/test_seq.c)
target_link_libraries(test_seq PRIVATE evtelem_pipeline PkgConfig::CMOCKA m)
foreach(t test_jsonscan test_seq)
  add_test(NAME ${t} COMMAND ${t})
endforeach()

# evtelemd without a source: refused by -n and at the start (file:line, exit 1); sources that
# provide no channel idle without CPU and stop on SIGTERM (about 5 s; both builds).
add_test(NAME daemon_nosource COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/integration/test_daemon_nosource.sh
         ${CMAKE_BINARY_DIR})
set_tests_properties(daemon_nosource PROPERTIES TIMEOUT 60)

# Options out of range and the coastdown fit's JSON by name (issue 15).
add_test(NAME cli_limits COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_cli_limits.sh
         $<TARGET_FILE:evtelem> ${PROJECT_SOURCE_DIR})
set_tests_properties(cli_limits PROPERTIES SKIP_RETURN_CODE 77)

# An archive is only ever one of ours (issue 15 item 5): another application's database, a
# newer schema, a text file, a FIFO and a damaged archive are refused by ingest, sessions,
# export, residual and evtelemd, each file left byte for byte (about 10 s; both builds).
add_test(NAME archive_guard COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_archive_guard.sh
         ${CMAKE_BINARY_DIR} ${PROJECT_SOURCE_DIR})
set_tests_properties(archive_guard PROPERTIES TIMEOUT 120 SKIP_RETURN_CODE 77)

# Small input mistakes (issue 15 item 8): bundle.ini too big or a folder, long bundle paths, a
# FIFO can.log, export -o on failure, evtelemd.conf's empty database, duplicate keys and
# fractional ports, bundle.ini [set] with file:line (about 10 s; both builds).
add_test(NAME cli_small_inputs COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_small_inputs.sh
         ${CMAKE_BINARY_DIR} ${PROJECT_SOURCE_DIR})
set_tests_properties(cli_small_inputs PROPERTIES TIMEOUT 120 SKIP_RETURN_CODE 77)

# evtelemd's recording: the last buffered second, written at close, on a full filesystem (a
# private tmpfs; skips with 77 where mount is not allowed; both builds, under a second).
add_executable(test_record_full daemon/test_record_full.c)
target_link_libraries(test_record_full PRIVATE evtelemd_core m)
add_test(NAME record_full COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/daemon/test_record_full.sh
         $<TARGET_FILE:test_record_full>)
set_tests_properties(record_full PROPERTIES TIMEOUT 60 SKIP_RETURN_CODE 77)

# Retention on a full 64 MiB tmpfs, filled about three times over by the real binary (issue 15
# item 1; root and unshare, else skipped loudly; ~30 s; plain build: the ASan build is slower
# and adds nothing to a shell test of the binary).
if(NOT ENABLE_SANITIZERS)
  add_test(NAME cli_fulldisk COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_fulldisk.sh
           $<TARGET_FILE:evtelem>)
  set_tests_properties(cli_fulldisk PROPERTIES TIMEOUT 300 SKIP_RETURN_CODE 77)
endif()

# SIGINT, SIGTERM and kill -9 at random points of a 3 h ingest (seed printed): the session is
# closed as interrupted with its rows' extent; export and residual warn; retention by age
# (issue 15 items 2-3; ~40 s; plain build, as above).
if(NOT ENABLE_SANITIZERS)
  add_test(NAME cli_interrupt COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_interrupt.sh
           $<TARGET_FILE:evtelem>)
  set_tests_properties(cli_interrupt PROPERTIES TIMEOUT 300 SKIP_RETURN_CODE 77)
endif()

# Re-ingest is idempotent: a bundle stored whole is not stored again (--force does), an
# interrupted one is replaced (issue 15 item 4; ~35 s; plain build, as above).
if(NOT ENABLE_SANITIZERS)
  add_test(NAME cli_reingest COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_reingest.sh
           $<TARGET_FILE:evtelem>)
  set_tests_properties(cli_reingest PROPERTIES TIMEOUT 300 SKIP_RETURN_CODE 77)
endif()

# ingest streams the logs and stores exactly what reading them whole stores, over clock
# offsets, shifted logs, error frames, --raw, --split, out-of-order and lagging logs (issue 15
# item 11; ~25 s plain; under the sanitizers too: the stream's queues are new code).
add_test(NAME cli_stream COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_stream.sh
         $<TARGET_FILE:evtelem>)
set_tests_properties(cli_stream PROPERTIES TIMEOUT 600 SKIP_RETURN_CODE 77)
# Raw frames in blocks back bit for bit (issue 22): every capture, a fuzzed log, selections,
# .zst logs, decode --db, an archive of schema 4, damaged blocks
add_test(NAME cli_raw COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_raw.sh
         ${CMAKE_BINARY_DIR} ${PROJECT_SOURCE_DIR})
set_tests_properties(cli_raw PROPERTIES TIMEOUT 300 SKIP_RETURN_CODE 77)

# evtelemd's start closes what a killed ingest left open, as interrupted with its rows' extent,
# and leaves a running ingest's session alone (issue 15 item 3; ~7 s; plain build, as above).
if(NOT ENABLE_SANITIZERS)
  add_test(NAME daemon_orphans COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/integration/test_daemon_orphans.sh
           ${CMAKE_BINARY_DIR})
  set_tests_properties(daemon_orphans PROPERTIES TIMEOUT 120 SKIP_RETURN_CODE 77)
endif()

# A real car's own bus (issue 19): speed, SOC, energy against an independent integration of a
# capture shaped like a real one; absent values absent; every message and summary strict JSON
# (a private mosquitto; about 10 s; both builds).
add_test(NAME cli_realbus COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_realbus.sh
         ${CMAKE_BINARY_DIR} ${PROJECT_SOURCE_DIR})
set_tests_properties(cli_realbus PROPERTIES TIMEOUT 300 SKIP_RETURN_CODE 77)

# evtelemd against a gpsd that sends garbage (a gpsd-protocol server of the test's own): none of
# it reaches a row, each refusal is counted in health, every message strict JSON (about 16 s;
# both builds, so the gpsd source also runs under the sanitizers).
add_test(NAME daemon_gpsd_garbage COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/integration/test_gpsd_garbage.sh
         ${CMAKE_BINARY_DIR})
set_tests_properties(daemon_gpsd_garbage PROPERTIES TIMEOUT 120 SKIP_RETURN_CODE 77)

# The archive under company (issue 20): two ingests at once store a bundle once, two first opens
# both migrate, a second evtelemd is refused, an ingest beside evtelemd is fine, a killed pid 1
# of a PID namespace leaves no session open for ever, SIGTERM with the broker gone exits at once
# (about 20 s; both builds).
add_test(NAME cli_writers COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_writers.sh
         ${CMAKE_BINARY_DIR} ${PROJECT_SOURCE_DIR})
set_tests_properties(cli_writers PROPERTIES TIMEOUT 300 SKIP_RETURN_CODE 77)

# Fuzz corpora replayed as ordinary regression tests (any compiler). The libFuzzer builds are
# made by run.sh with clang in its own build directory.
set(DEC_FUZZ_TARGETS dbc frame isotp nmea candump frameblock)
foreach(t IN LISTS DEC_FUZZ_TARGETS)
  add_executable(dec_fuzz_replay_${t} replay.c fuzz_${t}.c)
  target_include_directories(dec_fuzz_replay_${t} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(dec_fuzz_replay_${t} PRIVATE evtelem_decoders m)
  add_test(NAME dec_fuzz_corpus_${t}
           COMMAND dec_fuzz_replay_${t} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${t})
endforeach()

# The daemon's text parsers (INI reader, route files, vehicle profiles with the embedded
# presets: formats/; the OBD-II poller: pipeline/; the fleet collector's payload check: fleet/):
# evtelem_pipeline and evtelem_fleet bring formats, the model, the decoders and GSL.
set(DAEMON_FUZZ_TARGETS ini route profile obdpoll jsonscan)
foreach(t IN LISTS DAEMON_FUZZ_TARGETS)
  add_executable(daemon_fuzz_replay_${t} replay.c fuzz_${t}.c)
  target_include_directories(daemon_fuzz_replay_${t} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(daemon_fuzz_replay_${t} PRIVATE evtelem_pipeline evtelem_fleet m)
  add_test(NAME daemon_fuzz_corpus_${t}
           COMMAND daemon_fuzz_replay_${t} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${t})
endforeach()

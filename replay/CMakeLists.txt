# replay: the replayer (`evtelem replay`), the NMEA writer and the bundle synthesis; the demo.
# Uses pipeline, formats, model and decoders; nothing here may include fleet/, cli/ or daemon/.
add_library(evtelem_replay STATIC replay.c nmea_out.c synth_bundle.c)
target_include_directories(evtelem_replay PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(evtelem_replay PUBLIC evtelem_pipeline)

# decoders: bytes in, structs out; no I/O, no clock, no allocation per frame.
add_library(evtelem_decoders STATIC decoders.c dbc.c candump.c nmea.c isotp.c obd.c sigmap.c
            frameblock.c)
target_include_directories(evtelem_decoders PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(evtelem_decoders PUBLIC m)

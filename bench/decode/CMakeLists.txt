# Decode throughput: candump lines through the DBC decoder (prints figures, never pass/fail).
add_executable(bench_decode bench_decode.c)
target_link_libraries(bench_decode PRIVATE evtelem_decoders m)
target_compile_definitions(bench_decode PRIVATE
                           NETGAIN_DBC="${PROJECT_SOURCE_DIR}/decoders/dbc/netgain.dbc")

# Decoder tests (issue 3): cmocka against golden files copied under data/ (see data/README.md).
add_library(dec_test_support STATIC json_mini.c)
target_include_directories(dec_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})

function(dec_test name)
  add_executable(${name} ${name}.c)
  target_link_libraries(${name} PRIVATE dec_test_support PkgConfig::CMOCKA evtelem_decoders m)
  target_compile_definitions(${name} PRIVATE DEC_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data"
                             NETGAIN_DBC="${PROJECT_SOURCE_DIR}/decoders/dbc/netgain.dbc"
                             NETGAIN_MAP="${PROJECT_SOURCE_DIR}/decoders/dbc/netgain.map")
  add_test(NAME ${name} COMMAND ${name})
endfunction()

dec_test(test_dec_dbc)
dec_test(test_dec_candump)
dec_test(test_dec_nmea)
dec_test(test_dec_obd)
dec_test(test_dec_nmea_frames)
dec_test(test_dec_candump_time)
dec_test(test_dec_dbc_extract)
dec_test(test_dec_isotp_long)
dec_test(test_dec_sigmap_scale)
dec_test(test_dec_frameblock)

# The real binary: cantools' decode fixtures byte for byte, the JSON contract, exit statuses.
find_program(DEC_PYTHON3 python3)
if(DEC_PYTHON3)
  add_test(NAME test_dec_cli COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/test_dec_cli.sh
           $<TARGET_FILE:evtelem> ${CMAKE_CURRENT_SOURCE_DIR}/data)
endif()

# Fuzz corpus regression (tests/fuzz is owned by the decoders too).
add_subdirectory(${CMAKE_CURRENT_SOURCE_DIR}/../fuzz ${CMAKE_CURRENT_BINARY_DIR}/fuzz)

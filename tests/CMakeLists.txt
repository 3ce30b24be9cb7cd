# Unit tests: cmocka under ctest. Each test_<name>.c becomes one executable and one test.
set(EVTELEM_TEST_DATA ${CMAKE_CURRENT_SOURCE_DIR}/data)
function(evtelem_test name)
  add_executable(${name} unit/${name}.c)
  target_link_libraries(${name} PRIVATE evtelem_cli PkgConfig::CMOCKA m)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/daemon)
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

# A real mosquitto broker on a free loopback port, stopped for 30 s mid-replay (about 65 s).
add_test(NAME mqtt_broker_outage COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/integration/test_mqtt.sh
         $<TARGET_FILE:evtelem> ${PROJECT_SOURCE_DIR})
set_tests_properties(mqtt_broker_outage PROPERTIES TIMEOUT 300)

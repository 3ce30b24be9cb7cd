# Benchmarks print figures and ratios; they never pass or fail on time.
add_executable(bench_model bench_model.c)
target_link_libraries(bench_model PRIVATE evtelem_pipeline m)
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/decode/CMakeLists.txt)
  add_subdirectory(decode)
endif()
add_executable(bench_residual bench_residual.c)
target_link_libraries(bench_residual PRIVATE evtelem_pipeline m)
add_executable(bench_loop bench_loop.c)
target_link_libraries(bench_loop PRIVATE evtelem_pipeline m)
# bench/fleet.sh's simulated fleet (libmosquitto through the pipeline library's link)
add_executable(bench_fleet_load fleet_load.c)
target_link_libraries(bench_fleet_load PRIVATE evtelem_pipeline m)
# bench/raw.sh's storage floor: the same frames, parsed and inserted, nothing else
add_executable(bench_raw_baseline raw_baseline.c)
target_link_libraries(bench_raw_baseline PRIVATE evtelem_pipeline m)
# bench/long.sh's live analysis: evtelemd's live_effect path on a session, whole and windowed
add_executable(bench_live_window live_window.c)
target_link_libraries(bench_live_window PRIVATE evtelem_pipeline m)
# bench/raw.sh's live path: frames stored as evtelemd's [record] frames stores them
add_executable(bench_raw_live raw_live.c)
target_link_libraries(bench_raw_live PRIVATE evtelem_pipeline m)

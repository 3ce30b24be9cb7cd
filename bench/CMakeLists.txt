# Benchmarks print figures and ratios; they never pass or fail on time.
add_executable(bench_model bench_model.c)
target_link_libraries(bench_model PRIVATE evtelem_pipeline m)
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/decode/CMakeLists.txt)
  add_subdirectory(decode)
endif()
add_executable(bench_residual bench_residual.c)
target_link_libraries(bench_residual PRIVATE evtelem_pipeline m)

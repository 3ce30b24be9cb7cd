# model: the thesis's vehicle model. Numbers in, numbers out: no I/O, no clock, no allocation.
file(GLOB model_sources ${CMAKE_CURRENT_SOURCE_DIR}/*.c)
add_library(evtelem_model STATIC ${model_sources})
target_include_directories(evtelem_model PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
pkg_check_modules(GSL REQUIRED IMPORTED_TARGET gsl)
target_link_libraries(evtelem_model PUBLIC PkgConfig::GSL m)

# formats: the files people write and read: vehicle profiles and their presets, routes and
# drive tables, the export formats, the INI reader, whole-file reads, JSON/text output helpers,
# civil dates and the embedded presets and cycles. Uses model only (units, the vehicle and the
# loop's measured-drive struct); pipeline, fleet, replay, cli and daemon use it.
file(GLOB vehicle_presets ${PROJECT_SOURCE_DIR}/data/vehicles/*.ini)
file(GLOB motor_presets   ${PROJECT_SOURCE_DIR}/data/motors/*.ini)
file(GLOB pack_presets    ${PROJECT_SOURCE_DIR}/data/packs/*.ini)
file(GLOB cycle_files     ${PROJECT_SOURCE_DIR}/data/cycles/*.csv)
embed_files(${CMAKE_CURRENT_BINARY_DIR}/embed_vehicles.c vehicles ${vehicle_presets})
embed_files(${CMAKE_CURRENT_BINARY_DIR}/embed_motors.c motors ${motor_presets})
embed_files(${CMAKE_CURRENT_BINARY_DIR}/embed_packs.c packs ${pack_presets})
embed_files(${CMAKE_CURRENT_BINARY_DIR}/embed_cycles.c cycles ${cycle_files})

add_library(evtelem_formats STATIC
  drive.c
  drive_colmap.c
  exportfmt.c
  fileio.c
  ini.c
  output.c
  presets.c
  profile.c
  route.c
  ${CMAKE_CURRENT_BINARY_DIR}/embed_vehicles.c
  ${CMAKE_CURRENT_BINARY_DIR}/embed_motors.c
  ${CMAKE_CURRENT_BINARY_DIR}/embed_packs.c
  ${CMAKE_CURRENT_BINARY_DIR}/embed_cycles.c)
target_include_directories(evtelem_formats PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
# libxlsxwriter (BSD-2): the thesis's Excel "Output Results" workbook, rather than our own zip+XML
pkg_check_modules(XLSXWRITER REQUIRED IMPORTED_TARGET xlsxwriter)
# libzstd (Debian libzstd-dev): compressed recordings (can.log.zst), read and written by fileio.c
pkg_check_modules(ZSTD REQUIRED IMPORTED_TARGET libzstd)
target_link_libraries(evtelem_formats PUBLIC evtelem_model PkgConfig::XLSXWRITER PkgConfig::ZSTD m)

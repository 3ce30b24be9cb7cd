# pipeline: everything after a source, shared by `evtelem ingest` and evtelemd (see README.md).
# Uses model and decoders only; nothing here may include cli/, daemon/ or replay/ (their folders
# are not on this target's include path, so such an include fails to build).
file(GLOB vehicle_presets ${PROJECT_SOURCE_DIR}/data/vehicles/*.ini)
file(GLOB motor_presets   ${PROJECT_SOURCE_DIR}/data/motors/*.ini)
file(GLOB pack_presets    ${PROJECT_SOURCE_DIR}/data/packs/*.ini)
file(GLOB cycle_files     ${PROJECT_SOURCE_DIR}/data/cycles/*.csv)
file(GLOB schema_sql      ${PROJECT_SOURCE_DIR}/schema/*.sql)
list(SORT schema_sql) # applied in this order: 001_, 002_, ...
file(GLOB schema_pg_sql   ${PROJECT_SOURCE_DIR}/schema/pg/*.sql)
list(SORT schema_pg_sql)
file(GLOB dbc_defaults    ${PROJECT_SOURCE_DIR}/decoders/dbc/*.dbc ${PROJECT_SOURCE_DIR}/decoders/dbc/*.map)
embed_files(${CMAKE_CURRENT_BINARY_DIR}/embed_vehicles.c vehicles ${vehicle_presets})
embed_files(${CMAKE_CURRENT_BINARY_DIR}/embed_motors.c motors ${motor_presets})
embed_files(${CMAKE_CURRENT_BINARY_DIR}/embed_packs.c packs ${pack_presets})
embed_files(${CMAKE_CURRENT_BINARY_DIR}/embed_cycles.c cycles ${cycle_files})
embed_files(${CMAKE_CURRENT_BINARY_DIR}/embed_schema.c schema ${schema_sql})
embed_files(${CMAKE_CURRENT_BINARY_DIR}/embed_schema_pg.c schema_pg ${schema_pg_sql})
embed_files(${CMAKE_CURRENT_BINARY_DIR}/embed_dbc.c dbc ${dbc_defaults})

add_library(evtelem_pipeline STATIC
  align.c
  archive.c
  drive.c
  export.c
  feed.c
  fileio.c
  ingest.c
  ini.c
  log.c
  obdpoll.c
  output.c
  pipeline.c
  presets.c
  profile.c
  publish.c
  route.c
  src_file.c
  store.c
  collect.c
  jsonscan.c
  pgarchive.c
  pgpush.c
  residual_pg.c
  ${CMAKE_CURRENT_BINARY_DIR}/embed_vehicles.c
  ${CMAKE_CURRENT_BINARY_DIR}/embed_motors.c
  ${CMAKE_CURRENT_BINARY_DIR}/embed_packs.c
  ${CMAKE_CURRENT_BINARY_DIR}/embed_cycles.c
  ${CMAKE_CURRENT_BINARY_DIR}/embed_schema.c
  ${CMAKE_CURRENT_BINARY_DIR}/embed_schema_pg.c
  ${CMAKE_CURRENT_BINARY_DIR}/embed_dbc.c)
target_include_directories(evtelem_pipeline PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
pkg_check_modules(SQLITE REQUIRED IMPORTED_TARGET sqlite3)
# libxlsxwriter (BSD-2): the thesis's Excel "Output Results" workbook, rather than our own zip+XML
pkg_check_modules(XLSXWRITER REQUIRED IMPORTED_TARGET xlsxwriter)
pkg_check_modules(MOSQUITTO REQUIRED IMPORTED_TARGET libmosquitto)
# libpq (PostgreSQL's own client library, Debian libpq-dev): the fleet's central archive
pkg_check_modules(PQ REQUIRED IMPORTED_TARGET libpq)
target_link_libraries(evtelem_pipeline PUBLIC evtelem_model evtelem_decoders
  PkgConfig::SQLITE PkgConfig::XLSXWRITER PkgConfig::MOSQUITTO PkgConfig::PQ m)

include(GNUInstallDirs)
install(FILES ${dbc_defaults} DESTINATION ${CMAKE_INSTALL_DATADIR}/evtelem/dbc)

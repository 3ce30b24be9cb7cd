# pipeline: the way from a source to a row and a message, shared by `evtelem ingest` and
# evtelemd (see README.md). Uses formats, model and decoders only; nothing here may include
# fleet/, cli/, daemon/ or replay/ (their folders are not on this target's include path, so such
# an include fails to build).
file(GLOB schema_sql      ${PROJECT_SOURCE_DIR}/schema/*.sql)
list(SORT schema_sql) # applied in this order: 001_, 002_, ...
file(GLOB dbc_defaults    ${PROJECT_SOURCE_DIR}/decoders/dbc/*.dbc ${PROJECT_SOURCE_DIR}/decoders/dbc/*.map)
embed_files(${CMAKE_CURRENT_BINARY_DIR}/embed_schema.c schema ${schema_sql})
embed_files(${CMAKE_CURRENT_BINARY_DIR}/embed_dbc.c dbc ${dbc_defaults})

add_library(evtelem_pipeline STATIC
  align.c
  archive.c
  export.c
  feed.c
  frames.c
  ingest.c
  log.c
  obdpoll.c
  pipeline.c
  publish.c
  src_file.c
  store.c
  ${CMAKE_CURRENT_BINARY_DIR}/embed_schema.c
  ${CMAKE_CURRENT_BINARY_DIR}/embed_dbc.c)
target_include_directories(evtelem_pipeline PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
pkg_check_modules(SQLITE REQUIRED IMPORTED_TARGET sqlite3)
pkg_check_modules(MOSQUITTO REQUIRED IMPORTED_TARGET libmosquitto)
# libzstd (Debian libzstd-dev): the raw frames' blocks (frames.c), the format's reference library
pkg_check_modules(ZSTD REQUIRED IMPORTED_TARGET libzstd)
target_link_libraries(evtelem_pipeline PUBLIC evtelem_formats evtelem_model evtelem_decoders
  PkgConfig::SQLITE PkgConfig::MOSQUITTO PkgConfig::ZSTD m)

include(GNUInstallDirs)
install(FILES ${dbc_defaults} DESTINATION ${CMAKE_INSTALL_DATADIR}/evtelem/dbc)

# The raw frames to SQL: a loadable SQLite extension, raw_frames(SESSION, ...) (rawsql.c). Its
# sources are built again as position-independent code, frames.c with SQLite's API taken from
# the loading process (rawsql_frames.c: sqlite3ext.h first, then frames.c).
add_library(evtelem_rawsql MODULE rawsql.c rawsql_frames.c
  ${PROJECT_SOURCE_DIR}/decoders/frameblock.c ${PROJECT_SOURCE_DIR}/decoders/candump.c)
set_target_properties(evtelem_rawsql PROPERTIES PREFIX "")
target_include_directories(evtelem_rawsql PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}
  ${PROJECT_SOURCE_DIR}/decoders)
target_link_libraries(evtelem_rawsql PRIVATE PkgConfig::ZSTD m)
install(TARGETS evtelem_rawsql LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}/evtelem)

# fleet: the central side of many cars (docs/fleet.md): the PostgreSQL archive (pgarchive),
# the MQTT collector that stores every car's messages (collect), a car's archive pushed at full
# rate (pgpush), a central session read as a drive for the loop (residual_pg) and the payload
# check (jsonscan). Uses formats and model (and libpq, libmosquitto, SQLite); pipeline/ never
# includes fleet/ (not on its include path), and only cli/ uses it.
file(GLOB schema_pg_sql ${PROJECT_SOURCE_DIR}/schema/pg/*.sql)
list(SORT schema_pg_sql) # applied in this order: 001_, 002_, ...
embed_files(${CMAKE_CURRENT_BINARY_DIR}/embed_schema_pg.c schema_pg ${schema_pg_sql})

add_library(evtelem_fleet STATIC
  collect.c
  jsonscan.c
  pgarchive.c
  pgpush.c
  residual_pg.c
  ${CMAKE_CURRENT_BINARY_DIR}/embed_schema_pg.c)
target_include_directories(evtelem_fleet PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
pkg_check_modules(SQLITE REQUIRED IMPORTED_TARGET sqlite3)
pkg_check_modules(MOSQUITTO REQUIRED IMPORTED_TARGET libmosquitto)
# libpq (PostgreSQL's own client library, Debian libpq-dev): the fleet's central archive
pkg_check_modules(PQ REQUIRED IMPORTED_TARGET libpq)
target_link_libraries(evtelem_fleet PUBLIC evtelem_formats evtelem_model
  PkgConfig::SQLITE PkgConfig::MOSQUITTO PkgConfig::PQ m)

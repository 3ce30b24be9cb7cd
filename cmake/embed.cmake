# embed_files(OUT_C VAR_PREFIX FILE...): generate a C file that holds each file's bytes,
# so the binaries carry their presets, cycles and schema and need no data path at run time.
function(embed_files out_c prefix)
  set(deps)
  foreach(f IN LISTS ARGN)
    list(APPEND deps "${f}")
  endforeach()
  add_custom_command(
    OUTPUT "${out_c}"
    COMMAND ${CMAKE_COMMAND} -DOUT=${out_c} -DPREFIX=${prefix}
            "-DFILES=${deps}" -P ${PROJECT_SOURCE_DIR}/cmake/embed_run.cmake
    DEPENDS ${deps} ${PROJECT_SOURCE_DIR}/cmake/embed_run.cmake
    COMMENT "Embedding ${prefix} files"
    VERBATIM)
endfunction()

# dashboard: the live page and the reports' template, with no build step beyond copying.
# The page's own files and the npm packages' browser files (node_modules, from `npm ci` with
# the pinned package-lock.json) are copied to build/dashboard/ (what mosquitto's http_dir
# serves; installed to share/evtelem/dashboard). The reports' template, one HTML file with the
# same chart code and every script and style inline, is written to this folder's binary dir
# (report-shell.html) for cli/ to embed in evtelem. Copies are made at configure time with
# configure_file, which re-runs CMake from `cmake --build` whenever a source file changes.
# Sets EVTELEM_DASHBOARD (ON/OFF) and EVTELEM_REPORT_SHELL in the parent scope.
set(EVTELEM_NODE_MODULES ${PROJECT_SOURCE_DIR}/node_modules CACHE PATH
    "node_modules installed by `npm ci` (the dashboard's JavaScript packages)")
set(page_files index.html app.js evcharts.js style.css)
# the browser builds we use from each package, and their licences (shipped beside them)
set(vendor_files mqtt/dist/mqtt.min.js uplot/dist/uPlot.iife.min.js uplot/dist/uPlot.min.css
                 leaflet/dist/leaflet.js leaflet/dist/leaflet.css)
set(vendor_licenses mqtt/LICENSE.md uplot/LICENSE leaflet/LICENSE)

set(missing "")
foreach(f IN LISTS vendor_files vendor_licenses)
  if(NOT EXISTS ${EVTELEM_NODE_MODULES}/${f})
    list(APPEND missing ${f})
  endif()
endforeach()
if(missing)
  string(REPLACE ";" ", " missing "${missing}")
  message(WARNING
    "\n"
    "  ************************************************************************\n"
    "  dashboard: node_modules is missing or incomplete (${EVTELEM_NODE_MODULES}:\n"
    "  no ${missing}).\n"
    "  Run `npm ci` in ${PROJECT_SOURCE_DIR} (bash .ci/deps does it) and configure again.\n"
    "  This build has NO dashboard, `evtelem report` and `evtelem sim --report` say so\n"
    "  when run, and the browser tests skip.\n"
    "  ************************************************************************")
  set(EVTELEM_DASHBOARD OFF PARENT_SCOPE)
  return()
endif()
set(EVTELEM_DASHBOARD ON PARENT_SCOPE)

set(out ${CMAKE_BINARY_DIR}/dashboard)
foreach(f IN LISTS page_files)
  configure_file(${f} ${out}/${f} COPYONLY)
endforeach()
set(vendor_out "")
foreach(f IN LISTS vendor_files)
  get_filename_component(name ${f} NAME)
  configure_file(${EVTELEM_NODE_MODULES}/${f} ${out}/vendor/${name} COPYONLY)
  list(APPEND vendor_out ${out}/vendor/${name})
endforeach()
foreach(f IN LISTS vendor_licenses) # mqtt/LICENSE.md -> vendor/mqtt.LICENSE.md
  string(REPLACE "/" "." name "${f}")
  configure_file(${EVTELEM_NODE_MODULES}/${f} ${out}/vendor/${name} COPYONLY)
  list(APPEND vendor_out ${out}/vendor/${name})
endforeach()

# The reports' template: report.html with each /*@INLINE file@*/ replaced by that file of
# build/dashboard/ (scripts and styles inline: a report opens offline). A script that
# contained "</script" would end its element early: refused here.
set(shell_in ${CMAKE_CURRENT_SOURCE_DIR}/report.html)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${shell_in}
             ${CMAKE_CURRENT_SOURCE_DIR}/report.js)
configure_file(report.js ${CMAKE_CURRENT_BINARY_DIR}/report.js COPYONLY)
file(READ ${shell_in} shell)
string(REGEX MATCHALL "/\\*@INLINE [^@]+@\\*/" markers "${shell}")
foreach(m IN LISTS markers)
  string(REGEX REPLACE "^/\\*@INLINE ([^@]+)@\\*/$" "\\1" name "${m}")
  if(name STREQUAL "report.js")
    set(path ${CMAKE_CURRENT_BINARY_DIR}/report.js)
  else()
    set(path ${out}/${name})
  endif()
  file(READ ${path} body)
  string(TOLOWER "${body}" lower)
  string(FIND "${lower}" "</script" at)
  if(NOT at EQUAL -1)
    message(FATAL_ERROR "dashboard: ${path} contains \"</script\"; it cannot be inlined in a report")
  endif()
  string(REPLACE "${m}" "${body}" shell "${shell}")
endforeach()
set(EVTELEM_REPORT_SHELL ${CMAKE_CURRENT_BINARY_DIR}/report-shell.html PARENT_SCOPE)
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/report-shell.html.tmp "${shell}")
configure_file(${CMAKE_CURRENT_BINARY_DIR}/report-shell.html.tmp
               ${CMAKE_CURRENT_BINARY_DIR}/report-shell.html COPYONLY)

include(GNUInstallDirs)
foreach(f IN LISTS page_files)
  install(FILES ${out}/${f} DESTINATION ${CMAKE_INSTALL_DATADIR}/evtelem/dashboard)
endforeach()
install(FILES ${vendor_out} DESTINATION ${CMAKE_INSTALL_DATADIR}/evtelem/dashboard/vendor)

# The broker: systemd/evtelem-mosquitto.conf (a TCP listener for evtelemd, a read-only
# websockets listener serving this page) and its ACL, into mosquitto's conf.d with this
# install's paths (the file in the source names the Debian package's, /usr).
set(conf_d ${CMAKE_INSTALL_FULL_SYSCONFDIR}/mosquitto/conf.d)
file(READ ${PROJECT_SOURCE_DIR}/systemd/evtelem-mosquitto.conf mconf)
string(REPLACE "/usr/share/evtelem/dashboard" "${CMAKE_INSTALL_FULL_DATADIR}/evtelem/dashboard"
       mconf "${mconf}")
string(REPLACE "/etc/mosquitto/conf.d/" "${conf_d}/" mconf "${mconf}")
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/evtelem-mosquitto.conf.tmp "${mconf}")
configure_file(${CMAKE_CURRENT_BINARY_DIR}/evtelem-mosquitto.conf.tmp
               ${CMAKE_CURRENT_BINARY_DIR}/evtelem-mosquitto.conf COPYONLY)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS
             ${PROJECT_SOURCE_DIR}/systemd/evtelem-mosquitto.conf)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/evtelem-mosquitto.conf
              ${PROJECT_SOURCE_DIR}/systemd/evtelem-dashboard.acl DESTINATION ${conf_d})
set(EVTELEM_CONFFILES "${conf_d}/evtelem-mosquitto.conf\n${conf_d}/evtelem-dashboard.acl\n"
    PARENT_SCOPE)

# evtelem: telemetry logger and vehicle model for electric vehicles.
cmake_minimum_required(VERSION 3.18)
project(evtelem VERSION 0.1.0 LANGUAGES C)

set(CMAKE_C_STANDARD 17)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

option(ENABLE_WERROR "Treat compiler warnings as errors (CI turns this on)" OFF)
option(ENABLE_SANITIZERS "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(BUILD_TESTING "Build the cmocka unit tests" ON)

add_compile_options(-Wall -Wextra -Wshadow -Wstrict-prototypes -Wmissing-prototypes
                    -Wpointer-arith -Wcast-qual -Wwrite-strings -Wformat=2
                    -Wundef -Wvla -Wdouble-promotion)
# POSIX interfaces (getline, strtok_r, clock_gettime) without GNU extensions. 64-bit file
# offsets on 32-bit systems (armhf Raspberry Pi OS): logs and archives over 2 GB, and readdir on
# file systems with 64-bit inode numbers (it fails with EOVERFLOW otherwise). Not _TIME_BITS=64:
# Debian 12's armhf libgps has a 32-bit time_t in its structs.
add_compile_definitions(_POSIX_C_SOURCE=200809L _FILE_OFFSET_BITS=64)
if(ENABLE_WERROR)
  add_compile_options(-Werror)
endif()
if(ENABLE_SANITIZERS)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=all
                      -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined -fno-sanitize-recover=all)
endif()

find_package(PkgConfig REQUIRED)

include(cmake/embed.cmake)

# One library target per folder, each with its own include path, so that the dependency rule is
# enforced by the build: model and decoders link nothing of ours; formats links model; pipeline
# links formats, model and decoders; fleet links formats and model; replay links pipeline; cli
# links everything, daemon pipeline and replay; nothing links upward.
add_subdirectory(model)
add_subdirectory(decoders)
add_subdirectory(formats)
add_subdirectory(pipeline)
add_subdirectory(fleet)
add_subdirectory(replay)
# the browser side (dashboard/README.md): before cli/, which embeds the reports' template;
# its CMake files go to dashboard.cmake/ so that build/dashboard/ holds only the page
add_subdirectory(dashboard ${CMAKE_BINARY_DIR}/dashboard.cmake)
add_subdirectory(cli)
add_subdirectory(daemon)
add_subdirectory(bench)
# the broker snippet and the dashboard's ACL (dashboard/CMakeLists.txt) are conffiles too, and
# so is the central broker's ACL (cli/CMakeLists.txt)
if(EVTELEM_CONFFILES)
  file(APPEND ${CMAKE_BINARY_DIR}/daemon/conffiles "${EVTELEM_CONFFILES}")
endif()
file(APPEND ${CMAKE_BINARY_DIR}/daemon/conffiles "${EVTELEM_FLEET_CONFFILES}")

if(BUILD_TESTING)
  enable_testing()
  pkg_check_modules(CMOCKA REQUIRED IMPORTED_TARGET cmocka)
  add_subdirectory(tests)
endif()

# A .deb of everything `cmake --install` puts in place (configure with
# -DCMAKE_INSTALL_PREFIX=/usr for a package: the unit and the default configuration path are
# fixed at configure time). `cpack -G DEB --config build/CPackConfig.cmake`.
set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME evtelem)
set(CPACK_PACKAGE_VENDOR "evtelem")
set(CPACK_PACKAGE_CONTACT "evtelem developers <evtelem@localhost>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY
    "telemetry logger and vehicle model for electric vehicles (CAN, GPS, wind; SQLite, MQTT)")
set(CPACK_RESOURCE_FILE_LICENSE ${PROJECT_SOURCE_DIR}/LICENSE)
set(CPACK_PACKAGING_INSTALL_PREFIX ${CMAKE_INSTALL_PREFIX})
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SECTION misc)
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
set(CPACK_DEBIAN_PACKAGE_RECOMMENDS "gpsd, can-utils, mosquitto, mosquitto-clients, openssl")
include(CPack)

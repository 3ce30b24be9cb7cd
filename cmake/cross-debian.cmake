# Cross-compiling for the Raspberry Pi with Debian's cross compilers and multiarch -dev
# packages (.ci/cross), included by cross-aarch64.cmake and cross-armhf.cmake, which set
# EVTELEM_TRIPLET (a toolchain file is read again for every try_compile, without the cache, so
# the triplet cannot come from -D). The unit tests run under qemu-user.
set(CMAKE_SYSTEM_NAME Linux)
if(EVTELEM_TRIPLET MATCHES "^aarch64")
  set(CMAKE_SYSTEM_PROCESSOR aarch64)
  set(_qemu qemu-aarch64)
else()
  set(CMAKE_SYSTEM_PROCESSOR arm)
  set(_qemu qemu-arm)
endif()
set(CMAKE_C_COMPILER ${EVTELEM_TRIPLET}-gcc)
set(CMAKE_FIND_ROOT_PATH /usr/${EVTELEM_TRIPLET})
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
# BOTH: the multiarch libraries live in /usr/lib/<triplet> on the host root, and gsl.pc points
# into the build tree
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY BOTH)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE BOTH)
# pkg-config: the target's .pc files only
# (.ci/cross puts a gsl.pc for the target's GSL libraries in EVTELEM_CROSS_PKGCONFIG)
set(ENV{PKG_CONFIG_LIBDIR} $ENV{EVTELEM_CROSS_PKGCONFIG}:/usr/lib/${EVTELEM_TRIPLET}/pkgconfig:/usr/share/pkgconfig)
set(ENV{PKG_CONFIG_SYSROOT_DIR} "")
set(CMAKE_CROSSCOMPILING_EMULATOR ${_qemu};-L;/usr/${EVTELEM_TRIPLET})

# 32-bit Raspberry Pi OS (Debian armhf). See cross-debian.cmake.
set(EVTELEM_TRIPLET arm-linux-gnueabihf)
include(${CMAKE_CURRENT_LIST_DIR}/cross-debian.cmake)

# The Raspberry Pi 3/4/5 on a 64-bit OS (Debian arm64). See cross-debian.cmake.
set(EVTELEM_TRIPLET aarch64-linux-gnu)
include(${CMAKE_CURRENT_LIST_DIR}/cross-debian.cmake)

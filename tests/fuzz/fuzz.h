/* fuzz: the libFuzzer entry point every target defines (also driven by replay.c under gcc). */
#ifndef EVTELEM_FUZZ_H
#define EVTELEM_FUZZ_H

#include <stddef.h>
#include <stdint.h>

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

#endif

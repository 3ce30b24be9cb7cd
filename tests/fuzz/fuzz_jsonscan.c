/* fuzz_jsonscan: libFuzzer target for the collector's payload check (network input from any
 * MQTT client of the central broker); built and run by tests/fuzz/run.sh, its corpus replayed by
 * ctest (daemon_fuzz_corpus_jsonscan).
 * An accepted payload is also checked against the grammar's cheapest invariants: it starts
 * with '{' after blanks, ends with '}' before blanks, and holds no byte below 0x20 but blanks. */
#include <stdlib.h>

#include "fuzz.h"
#include "jsonscan.h"

static int blank(uint8_t c)
{
    return c == ' ' || c == '\t' || c == '\n' || c == '\r';
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    struct jsonscan_key k[] = {{"seq", 0, 0}, {"session", 0, 0}, {"ts", 0, 0}};
    size_t off = 0, a = 0, b = size;
    const char *why = NULL;
    if (jsonscan_object((const char *)data, size, k, 3, &off, &why) != 0) {
        if (off > size || !why)
            abort();
        return 0;
    }
    while (a < size && blank(data[a]))
        a++;
    while (b > a && blank(data[b - 1]))
        b--;
    if (a >= b || data[a] != '{' || data[b - 1] != '}')
        abort();
    for (size_t i = 0; i < size; i++)
        if (data[i] < 0x20 && !blank(data[i]))
            abort();
    return 0;
}

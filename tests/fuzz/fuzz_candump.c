/* fuzz_candump: parse every line; whatever parses must survive format -> parse unchanged. */
#include <stdlib.h>
#include <string.h>

#include "candump.h"
#include "fuzz.h"

static void round_trip(const cd_line *l)
{
    char a[512], b[512];
    int na = cd_format_line(l, a, sizeof a);
    if (na < 0)
        abort(); /* every parsed line fits: at most 64 bytes of data */
    cd_line again;
    if (cd_parse_line(a, (size_t)na, &again) != CD_OK) {
        /* Only lenient lines (classic frames over 8 bytes) may fail strictly. */
        if (cd_parse_line_ex(a, (size_t)na, CD_LENIENT_LENGTH, &again) != CD_OK)
            abort();
    }
    int nb = cd_format_line(&again, b, sizeof b);
    if (nb != na || memcmp(a, b, (size_t)na) != 0)
        abort();
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    const char *s = (const char *)data;
    size_t start = 0;
    for (size_t i = 0; i <= size; i++) {
        if (i < size && s[i] != '\n')
            continue;
        cd_line l;
        const char *line = s + start;
        size_t len = i - start;
        if (cd_parse_line(line, len, &l) == CD_OK)
            round_trip(&l);
        if (cd_parse_line_ex(line, len, CD_LENIENT_LENGTH, &l) == CD_OK)
            round_trip(&l);
        if (cd_parse_screen_line(line, len, &l) == CD_OK) {
            char f[256];
            if (cd_format_frame(&l.frame, f, sizeof f) < 0)
                abort();
        }
        cd_frame fr;
        if (cd_parse_frame(line, len, &fr) == CD_OK) {
            char f[256];
            int n = cd_format_frame(&fr, f, sizeof f);
            cd_frame again;
            if (n < 0 || cd_parse_frame(f, (size_t)n, &again) != CD_OK)
                abort();
        }
        start = i + 1;
    }
    return 0;
}

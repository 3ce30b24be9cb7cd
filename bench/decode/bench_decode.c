/* bench_decode: candump lines through the DBC decoder, in frames per second on one core.
 * Prints figures and ratios (best of REPS runs, default 5); never passes or fails on time.
 * usage: bench_decode [DBC LOG [REPS]]  (default: the NetGain DBC, a generated 1M-frame log) */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "candump.h"
#include "dbc.h"

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec * 1e-9;
}

static char *slurp(const char *path, size_t *len)
{
    FILE *f = fopen(path, "rb");
    if (!f)
        return NULL;
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    rewind(f);
    char *b = malloc((size_t)n + 1);
    if (b && fread(b, 1, (size_t)n, f) != (size_t)n) {
        free(b);
        b = NULL;
    }
    fclose(f);
    if (b)
        b[n] = '\0';
    *len = (size_t)n;
    return b;
}

/* A drive-like NetGain log: STATUS and MOTOR alternating every 50 ms. */
static char *generate(size_t frames, size_t *len)
{
    size_t cap = frames * 64 + 1, n = 0;
    char *b = malloc(cap);
    uint32_t x = 12345;
    for (size_t i = 0; b && i < frames; i++) {
        uint8_t d[8];
        for (int k = 0; k < 8; k++) {
            x = x * 1103515245u + 12345u;
            d[k] = (uint8_t)(x >> 16);
        }
        uint64_t us = 1700000000000000ull + i * 50000ull;
        n += (size_t)snprintf(b + n, cap - n,
                              "(%010llu.%06llu) can0 %s#%02X%02X%02X%02X%02X%02X%02X%02X\n",
                              (unsigned long long)(us / 1000000), (unsigned long long)(us % 1000000),
                              (i & 1) ? "18FF11EF" : "18FF10EF", d[0], d[1], d[2], d[3], d[4], d[5],
                              d[6], d[7]);
    }
    *len = n;
    return b;
}

int main(int argc, char **argv)
{
    const char *dbc_path = argc > 2 ? argv[1] : NETGAIN_DBC;
    size_t dlen, llen;
    char *dtext = slurp(dbc_path, &dlen);
    if (!dtext) {
        fprintf(stderr, "bench_decode: cannot read %s\n", dbc_path);
        return 1;
    }
    dbc_db *db;
    dbc_error err;
    if (dbc_load(dtext, dlen, dbc_path, &db, &err) != DBC_OK) {
        fprintf(stderr, "bench_decode: %s\n", err.text);
        return 1;
    }
    free(dtext);
    char *log = argc > 2 ? slurp(argv[2], &llen) : generate(1000000, &llen);
    if (!log) {
        fprintf(stderr, "bench_decode: no log\n");
        return 1;
    }
    size_t nlines = 0;
    for (size_t i = 0; i < llen; i++)
        nlines += log[i] == '\n';
    cd_frame *frames = malloc((nlines + 1) * sizeof *frames);
    dbc_value *vals = malloc((dbc_max_signals(db) + 1) * sizeof *vals);
    if (!frames || !vals) {
        fprintf(stderr, "bench_decode: out of memory\n");
        free(frames);
        free(vals);
        free(log);
        dbc_free(db);
        return 1;
    }
    int reps = argc > 3 ? atoi(argv[3]) : 5;
    if (reps < 1)
        reps = 1;

    /* 1. candump line parsing only. */
    size_t parsed = 0;
    double t_parse = 1e9, t0;
    for (int r = 0; r < reps; r++) {
        t0 = now_s();
        parsed = 0;
        const char *p = log, *end = log + llen;
        while (p < end) {
            const char *nl = memchr(p, '\n', (size_t)(end - p));
            size_t n = nl ? (size_t)(nl - p) : (size_t)(end - p);
            cd_line l;
            if (cd_parse_line(p, n, &l) == CD_OK)
                frames[parsed++] = l.frame;
            p += n + 1;
        }
        double t = now_s() - t0;
        t_parse = t < t_parse ? t : t_parse;
    }

    /* 2. decoding only: lookup + every signal of every frame. */
    volatile double sink = 0;
    size_t decoded = 0, sigs = 0;
    int dreps = reps * 4;
    double t_dec = 1e9;
    for (int r = 0; r < dreps; r++) {
        t0 = now_s();
        decoded = sigs = 0;
        for (size_t i = 0; i < parsed; i++) {
            const dbc_message *m = dbc_find(db, frames[i].id, frames[i].extended);
            if (!m || dbc_decode(m, frames[i].data, frames[i].len, 0, vals) != DBC_OK)
                continue;
            decoded++;
            sigs += m->n_signals;
            sink += vals[0].value;
        }
        double t = now_s() - t0;
        t_dec = t < t_dec ? t : t_dec;
    }

    /* 3. both, as `evtelem decode` does per line. */
    double t_both = 1e9;
    for (int r = 0; r < reps; r++) {
        t0 = now_s();
        const char *p = log, *end = log + llen;
        while (p < end) {
            const char *nl = memchr(p, '\n', (size_t)(end - p));
            size_t n = nl ? (size_t)(nl - p) : (size_t)(end - p);
            cd_line l;
            if (cd_parse_line(p, n, &l) == CD_OK) {
                const dbc_message *m = dbc_find(db, l.frame.id, l.frame.extended);
                if (m && dbc_decode(m, l.frame.data, l.frame.len, 0, vals) == DBC_OK)
                    sink += vals[0].value;
            }
            p += n + 1;
        }
        double t = now_s() - t0;
        t_both = t < t_both ? t : t_both;
    }

    printf("bench_decode: %s, %zu lines, %zu frames parsed, %zu decoded (%zu signals)\n",
           argc > 2 ? argv[2] : "generated NetGain log", nlines, parsed, decoded, sigs);
    printf("  candump parse only      %8.2f M frames/s\n", (double)parsed / t_parse / 1e6);
    printf("  DBC decode only         %8.2f M frames/s  (%.1f M signals/s)\n",
           (double)parsed / t_dec / 1e6, (double)sigs / t_dec / 1e6);
    printf("  parse + decode          %8.2f M frames/s\n", (double)parsed / t_both / 1e6);
    printf("  time ratios: decode / parse %.2f, (parse + decode) / parse %.2f  (best of %d runs)\n",
           t_dec / t_parse, t_both / t_parse, reps);
    free(frames);
    free(vals);
    free(log);
    dbc_free(db);
    return sink == 12345.678 ? 1 : 0;
}

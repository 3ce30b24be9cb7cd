/* raw_live: evtelemd's [record] frames path without a bus: a candump log's frames into an
 * archive's session the way the daemon stores them (store_add_frame_rec as they come, the
 * store's open block committed with every flush, a flush each second of the log's time: the
 * daemon's commit interval), at full speed. bench/raw.sh runs it under GNU time for the bytes
 * written to the disk per hour of bus (what wears an SD card) beside the file's size.
 * Usage: raw_live CAN_LOG DB */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "candump.h"
#include "fileio.h"
#include "store.h"

struct ctx {
    struct store *st;
    int64_t session, next_ns, first_ns, last_ns;
    long frames, bad;
};

static int line(void *vc, char *text, size_t len, long lineno)
{
    struct ctx *c = vc;
    cd_line l;
    fb_frame fr;
    (void)lineno;
    if (cd_parse_line(text, len, &l) != CD_OK) {
        c->bad++;
        return 0;
    }
    memset(&fr, 0, sizeof(fr));
    fr.t_ns = cd_time_ns(&l);
    memcpy(fr.iface, l.iface, sizeof(fr.iface));
    fr.f = l.frame;
    if (c->frames == 0)
        c->next_ns = (c->first_ns = fr.t_ns) + 1000000000;
    while (fr.t_ns >= c->next_ns) { /* the daemon's commit, once a second */
        store_flush(c->st);
        c->next_ns += 1000000000;
    }
    c->last_ns = fr.t_ns;
    c->frames++;
    return store_add_frame_rec(c->st, c->session, &fr) == 0 ? 0 : -1;
}

int main(int argc, char **argv)
{
    struct store_opts o = {0};
    struct store_session s = {"raw_live", "bench", NULL, "bench/raw_live", NULL, NULL, 0, 0.0};
    struct ctx c = {0};
    char err[512];
    if (argc != 3) {
        fputs("usage: raw_live CAN_LOG DB\n", stderr);
        return 2;
    }
    o.path = argv[2];
    if (store_open(&c.st, &o, err, sizeof(err)) != 0) {
        fprintf(stderr, "raw_live: %s\n", err);
        return 1;
    }
    store_frames_commit_partial(c.st, 1);
    if (store_session_begin(c.st, &s, &c.session) != 0 ||
        fileio_lines(argv[1], line, &c) != 0) {
        fprintf(stderr, "raw_live: %s\n", store_error(c.st));
        store_close(c.st);
        return 1;
    }
    if (store_session_end_frames(c.st, c.session, "bench") != 0)
        fprintf(stderr, "raw_live: %s\n", store_error(c.st));
    store_close(c.st);
    printf("%ld frames over %.1f s, %ld lines not frames\n", c.frames,
           (double)(c.last_ns - c.first_ns) * 1e-9, c.bad);
    return 0;
}

/* cmd_replay: `evtelem replay BUNDLE --can IFACE`: plays a recorded bundle back in real time,
 * the CAN log onto a (v)can interface and the GPS and wind lines into ptys, all on one absolute
 * CLOCK_MONOTONIC schedule (each event is due at start + (t - t0) / speed; sleeping until an
 * absolute time never accumulates drift), so that the live daemon sees the drive as the car
 * produced it. */
#define _GNU_SOURCE /* Linux interfaces: SocketCAN, ptys */
#include <errno.h>
#include <limits.h>
#include <fcntl.h>
#include <getopt.h>
#include <math.h>
#include <net/if.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include <linux/can.h>
#include <linux/can/raw.h>

#include "candump.h"
#include "replay.h"
#include "export.h"
#include "fileio.h"
#include "ini.h"

#define MAX_IFMAP 8

struct ev {
    double t;         /* on the CAN logger's clock */
    int kind;         /* 0 CAN, 1 GPS, 2 wind */
    size_t off, len;  /* the line in its file's text */
};

struct replay_if {
    char from[17], to[IFNAMSIZ]; /* from "" = every log interface */
    int fd;
};

struct bundle_offsets {
    double gps, wind;
};

static int offsets_key(void *ctx, int line, const char *section, const char *key, const char *value)
{
    struct bundle_offsets *o = ctx;
    (void)line;
    if (strcmp(section, "bundle") == 0 && strcmp(key, "gps_offset_s") == 0)
        o->gps = atof(value);
    else if (strcmp(section, "bundle") == 0 && strcmp(key, "wind_offset_s") == 0)
        o->wind = atof(value);
    return 0;
}

static void usage(FILE *f)
{
    fputs(
"NAME\n"
"    evtelem replay - play a recorded drive back onto CAN and into ptys, in real time\n"
"\n"
"SYNOPSIS\n"
"    evtelem replay BUNDLE --can IFACE|LOGIF=IFACE [--can ...] [--gps-pty LINK]\n"
"                   [--wind-pty LINK] [--speed X] [--loop] [--gps-offset S]\n"
"                   [--start-delay S] [--quiet]\n"
"    evtelem replay --db ARCHIVE --session N --can IFACE|LOGIF=IFACE [--can ...]\n"
"                   [--speed X] [--loop] [--start-delay S] [--quiet]\n"
"\n"
"DESCRIPTION\n"
"    Sends BUNDLE's can.log frames on the interfaces (a vcan in the lab), and writes the\n"
"    gps.nmea and wind.nmea lines into pseudo-terminals whose slave paths are linked at LINK\n"
"    (give the GPS link to gpsd, e.g. `gpsd -n -N LINK`, and the wind link to evtelemd's\n"
"    [serial] path), each at its recorded time, on one absolute monotonic schedule: over an\n"
"    hour the replay ends within milliseconds of the log's length at --speed 1. The GPS and\n"
"    wind lines need their receive-time prefixes; their clock offset from the CAN logger\n"
"    (bundle.ini's gps_offset_s and wind_offset_s, or --gps-offset) is taken off so that all\n"
"    three arrive together as on the car. A compressed recording (can.log.zst, ...: evtelemd's\n"
"    [record] compress) is read as it is.\n"
"    With --db, the frames of a session of the archive (ingest --raw, evtelemd's [record]\n"
"    frames) are sent instead, on their stored times; the archive holds no NMEA lines.\n"
"\n"
"OPTIONS\n"
"    --can IFACE      send every logged interface's frames on IFACE; LOGIF=IFACE maps one\n"
"    --gps-pty LINK   create a pty for the GPS lines and link its slave at LINK\n"
"    --wind-pty LINK  the same for the anemometer's lines\n"
"    --speed X        X times real time (default 1)\n"
"    --loop           start again at the end, until interrupted\n"
"    --gps-offset S   the GPS logger's clock minus the CAN logger's (overrides bundle.ini)\n"
"    --start-delay S  wait S seconds after creating the ptys before playing (default 0.2),\n"
"                     so that gpsd and evtelemd can open them\n"
"    --quiet          no summary\n"
"    --db ARCHIVE     play a session's raw frames from this archive (no BUNDLE)\n"
"    --session N      that session, as `evtelem sessions` lists it (1 or more)\n"
"\n"
"EXIT STATUS\n"
"    0 played, 1 failure (an interface or file that cannot be used at the start), 2 usage.\n"
"    Frames that cannot be sent (transmit queue full, link down) are counted, not retried; an\n"
"    interface removed and added again is bound again by name.\n",
        f);
}

static int ev_cmp(const void *a, const void *b)
{
    const struct ev *x = a, *y = b;
    if (x->t != y->t)
        return x->t < y->t ? -1 : 1;
    return x->kind != y->kind ? x->kind - y->kind : (x->off < y->off ? -1 : x->off > y->off);
}

static int push_ev(struct ev **a, size_t *n, size_t *cap, struct ev e)
{
    if (*n == *cap) {
        size_t nc = *cap ? *cap * 2 : 4096;
        struct ev *b = realloc(*a, nc * sizeof(*b));
        if (!b)
            return -1;
        *a = b;
        *cap = nc;
    }
    (*a)[(*n)++] = e;
    return 0;
}

/* Indexes the lines of text with a "(seconds)" prefix; others are counted in *skipped. */
static int index_lines(const char *text, size_t len, int kind, double shift, struct ev **a,
                       size_t *n, size_t *cap, long *skipped)
{
    for (size_t p = 0; p < len;) {
        const char *nl = memchr(text + p, '\n', len - p);
        size_t ll = nl ? (size_t)(nl - (text + p)) : len - p;
        char *end;
        double t;
        if (ll > 0 && text[p] == '(') {
            t = strtod(text + p + 1, &end);
            if (end > text + p + 1 && end < text + p + ll && *end == ')' && isfinite(t)) {
                if (push_ev(a, n, cap, (struct ev){t - shift, kind, p, ll}) != 0)
                    return -1;
            } else
                (*skipped)++;
        } else if (ll > 0 && text[p] != '#')
            (*skipped)++;
        p += ll + 1;
    }
    return 0;
}

static int open_can(struct replay_if *m, char *err, size_t len)
{
    struct sockaddr_can addr;
    int one = 1;
    unsigned idx = if_nametoindex(m->to);
    if (idx == 0) {
        snprintf(err, len, "%s: no such interface", m->to);
        return -1;
    }
    m->fd = socket(PF_CAN, SOCK_RAW | SOCK_CLOEXEC, CAN_RAW);
    if (m->fd < 0) {
        snprintf(err, len, "%s: %s", m->to, strerror(errno));
        return -1;
    }
    setsockopt(m->fd, SOL_CAN_RAW, CAN_RAW_FD_FRAMES, &one, sizeof(one));
    memset(&addr, 0, sizeof(addr));
    addr.can_family = AF_CAN;
    addr.can_ifindex = (int)idx;
    if (bind(m->fd, (struct sockaddr *)&addr, sizeof(addr)) != 0) {
        snprintf(err, len, "%s: bind: %s", m->to, strerror(errno));
        return -1;
    }
    return 0;
}

/* A pty whose slave is linked at link; returns the master (non-blocking) and keeps the slave
 * open in *slave so that the line does not hang up between readers. */
static int open_pty(const char *link, int *slave, char *err, size_t len)
{
    int m = posix_openpt(O_RDWR | O_NOCTTY | O_CLOEXEC);
    const char *name;
    struct termios tio;
    if (m < 0 || grantpt(m) != 0 || unlockpt(m) != 0 || !(name = ptsname(m))) {
        snprintf(err, len, "pty: %s", strerror(errno));
        return -1;
    }
    *slave = open(name, O_RDWR | O_NOCTTY | O_CLOEXEC);
    if (*slave >= 0 && tcgetattr(*slave, &tio) == 0) {
        cfmakeraw(&tio);
        tcsetattr(*slave, TCSANOW, &tio);
    }
    unlink(link);
    if (symlink(name, link) != 0) {
        snprintf(err, len, "%s: %s", link, strerror(errno));
        close(m);
        return -1;
    }
    fcntl(m, F_SETFL, fcntl(m, F_GETFL) | O_NONBLOCK);
    return m;
}

static double mono_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec * 1e-9;
}

static void sleep_until(double t)
{
    struct timespec ts = {(time_t)floor(t), (long)((t - floor(t)) * 1e9)};
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, NULL) == EINTR)
        ;
}

int cmd_replay(int argc, char **argv)
{
    static const struct option opts[] = {
        {"can", required_argument, NULL, 'c'},      {"gps-pty", required_argument, NULL, 'g'},
        {"wind-pty", required_argument, NULL, 'w'}, {"speed", required_argument, NULL, 's'},
        {"loop", no_argument, NULL, 'l'},           {"gps-offset", required_argument, NULL, 'o'},
        {"quiet", no_argument, NULL, 'q'},          {"help", no_argument, NULL, 'h'},
        {"start-delay", required_argument, NULL, 'd'},
        {"db", required_argument, NULL, 'D'},       {"session", required_argument, NULL, 'S'},
        {NULL, 0, NULL, 0}};
    const char *db = NULL;
    long long session = 0;
    struct replay_if map[MAX_IFMAP];
    int n_map = 0, loop = 0, quiet = 0, rc = 1, c;
    const char *gps_link = NULL, *wind_link = NULL, *bundle;
    double speed = 1.0, gps_off = NAN, delay = 0.2;
    char *text[3] = {NULL, NULL, NULL}, path[PATH_MAX], err[512];
    size_t tlen[3] = {0, 0, 0}, n_ev = 0, cap = 0;
    struct ev *evs = NULL;
    long skipped = 0, sent = 0, lines = 0, late = 0, dropped = 0, send_err = 0, loops = 0;
    int pty[3] = {-1, -1, -1}, slave[3] = {-1, -1, -1};
    struct bundle_offsets bo = {0.0, NAN};
    double worst_late = 0.0, t_start_wall = 0.0, span = 0.0;

    optind = 1;
    opterr = 0;
    while ((c = getopt_long(argc, argv, "h", opts, NULL)) != -1) {
        char *end;
        switch (c) {
        case 'c': {
            const char *eq = strchr(optarg, '=');
            const char *to = eq ? eq + 1 : optarg;
            if (n_map == MAX_IFMAP || strlen(to) >= IFNAMSIZ || !*to ||
                (eq && (size_t)(eq - optarg) >= sizeof(map[0].from))) {
                fprintf(stderr, "evtelem replay: --can '%s': IFACE or LOGIF=IFACE (at most %d)\n",
                        optarg, MAX_IFMAP);
                return 2;
            }
            snprintf(map[n_map].from, sizeof(map[0].from), "%.*s", eq ? (int)(eq - optarg) : 0,
                     optarg);
            snprintf(map[n_map].to, sizeof(map[0].to), "%s", to);
            map[n_map++].fd = -1;
            break;
        }
        case 'g': gps_link = optarg; break;
        case 'w': wind_link = optarg; break;
        case 's':
            speed = strtod(optarg, &end);
            if (end == optarg || *end || !(speed > 0.0 && speed <= 1000.0)) {
                fprintf(stderr, "evtelem replay: --speed '%s': above 0, at most 1000\n", optarg);
                return 2;
            }
            break;
        case 'l': loop = 1; break;
        case 'o':
            gps_off = strtod(optarg, &end);
            if (end == optarg || *end || !(fabs(gps_off) <= 86400.0)) {
                fprintf(stderr, "evtelem replay: --gps-offset '%s': seconds\n", optarg);
                return 2;
            }
            break;
        case 'q': quiet = 1; break;
        case 'd':
            delay = strtod(optarg, &end);
            if (end == optarg || *end || !(delay >= 0.0 && delay <= 3600.0)) {
                fprintf(stderr, "evtelem replay: --start-delay '%s': 0 to 3600 s\n", optarg);
                return 2;
            }
            break;
        case 'D': db = optarg; break;
        case 'S':
            session = strtoll(optarg, &end, 10);
            if (end == optarg || *end || session < 1) {
                fprintf(stderr, "evtelem replay: --session '%s': a session id (1, 2, ...)\n", optarg);
                return 2;
            }
            break;
        case 'h': usage(stdout); return 0;
        default:
            fprintf(stderr, "evtelem replay: %s: unknown option or missing value\n"
                            "Try 'evtelem replay --help'.\n", argv[optind - 1]);
            return 2;
        }
    }
    if (db) {
        /* a session's frames from the archive (ingest --raw, evtelemd's [record] frames) */
        FILE *m;
        char e[640];
        if (optind != argc || session < 1 || n_map == 0 || gps_link || wind_link) {
            fprintf(stderr, "evtelem replay: --db %s: %s\nTry 'evtelem replay --help'.\n", db,
                    session < 1 ? "needs --session N" : optind != argc ? "no BUNDLE with --db"
                    : n_map == 0 ? "give --can"
                                 : "the archive holds the frames, not the NMEA lines: --can only");
            return 2;
        }
        if (!(m = open_memstream(&text[0], &tlen[0]))) {
            fputs("evtelem replay: out of memory\n", stderr);
            return 1;
        }
        if (export_candump(db, session, -HUGE_VAL, HUGE_VAL, NULL, 0, m, NULL, NULL, e,
                           sizeof(e)) != 0) {
            fclose(m);
            free(text[0]);
            fprintf(stderr, "evtelem replay: %s\n", e);
            return 1;
        }
        fclose(m);
        if (index_lines(text[0], tlen[0], 0, 0.0, &evs, &n_ev, &cap, &skipped) != 0) {
            fputs("evtelem replay: out of memory\n", stderr);
            goto out;
        }
        bundle = db;
        goto play;
    }
    if (optind + 1 != argc || (n_map == 0 && !gps_link && !wind_link)) {
        fprintf(stderr, "evtelem replay: %s\nTry 'evtelem replay --help'.\n",
                optind + 1 != argc ? "give exactly one BUNDLE folder"
                                   : "nothing to play onto: give --can, --gps-pty or --wind-pty");
        return 2;
    }
    bundle = argv[optind];
    /* 20 bytes: "/bundle.ini" and the longest log name; a cut path would name another file */
    if (strlen(bundle) + 20 >= sizeof(path)) {
        fprintf(stderr, "evtelem replay: %.200s...: a path longer than the system's limit\n", bundle);
        return 1;
    }
    snprintf(path, sizeof(path), "%s/bundle.ini", bundle);
    {
        size_t n;
        char *ini = fileio_read(path, (size_t)1 << 20, &n);
        int bad = 0;
        if (!ini && errno != ENOENT) { /* too big, a folder or a FIFO: not "no bundle.ini" */
            fprintf(stderr, "evtelem replay: %s: %s\n", path, fileio_strerror(errno));
            return 1;
        }
        if (ini && ini_parse(ini, n, offsets_key, &bo, &bad) != 0) {
            fprintf(stderr, "evtelem replay: %s:%d: syntax error\n", path, bad);
            free(ini);
            return 1;
        }
        free(ini);
    }
    if (isfinite(gps_off))
        bo.gps = gps_off;
    if (!isfinite(bo.wind))
        bo.wind = bo.gps;
    {
        static const char *const names[3] = {"can.log", "gps.nmea", "wind.nmea"};
        const int wanted[3] = {n_map > 0, gps_link != NULL, wind_link != NULL};
        const double shift[3] = {0.0, bo.gps, bo.wind};
        for (int k = 0; k < 3; k++) {
            if (!wanted[k])
                continue;
            char plain[sizeof(path)];
            snprintf(plain, sizeof(plain), "%s/%s", bundle, names[k]);
            fileio_or_zst(plain, path, sizeof(path)); /* (a compressed recording: NAME.zst) */
            text[k] = fileio_read(path, SIZE_MAX / 2, &tlen[k]); /* all of it (4 GiB overflows a 32-bit size_t) */
            if (!text[k]) {
                fprintf(stderr, "evtelem replay: %s: %s\n", path, fileio_strerror(errno));
                goto out;
            }
            if (index_lines(text[k], tlen[k], k, shift[k], &evs, &n_ev, &cap, &skipped) != 0) {
                fputs("evtelem replay: out of memory\n", stderr);
                goto out;
            }
        }
    }
play:
    if (n_ev == 0) {
        fprintf(stderr, "evtelem replay: %s: no time-stamped lines to play\n", bundle);
        goto out;
    }
    qsort(evs, n_ev, sizeof(*evs), ev_cmp);
    span = evs[n_ev - 1].t - evs[0].t;
    for (int i = 0; i < n_map; i++)
        if (open_can(&map[i], err, sizeof(err)) != 0) {
            fprintf(stderr, "evtelem replay: %s\n", err);
            goto out;
        }
    if ((gps_link && (pty[1] = open_pty(gps_link, &slave[1], err, sizeof(err))) < 0) ||
        (wind_link && (pty[2] = open_pty(wind_link, &slave[2], err, sizeof(err))) < 0)) {
        fprintf(stderr, "evtelem replay: %s\n", err);
        goto out;
    }
    if (!quiet)
        fprintf(stderr, "evtelem replay: %zu events over %.1f s at %gx%s%s%s%s%s\n", n_ev, span,
                speed, gps_link ? "; GPS pty " : "", gps_link ? gps_link : "",
                wind_link ? "; wind pty " : "", wind_link ? wind_link : "",
                loop ? "; looping" : "");
    t_start_wall = mono_s() + delay; /* a moment for the readers of the ptys to open them */
    do { // NOLINT(bugprone-infinite-loop): --loop replays until a signal stops it
        double base = t_start_wall + (double)loops * (span + 1.0) / speed;
        for (size_t i = 0; i < n_ev; i++) {
            const struct ev *e = &evs[i];
            double due = base + (e->t - evs[0].t) / speed, now = mono_s();
            const char *line = text[e->kind] + e->off;
            if (due > now)
                sleep_until(due);
            else if (now - due > 0.01) {
                late++;
                worst_late = fmax(worst_late, now - due);
            }
            if (e->kind == 0) {
                cd_line l;
                struct canfd_frame f;
                struct replay_if *m = NULL;
                if (cd_parse_line(line, e->len, &l) != CD_OK)
                    continue;
                for (int k = 0; k < n_map && !m; k++)
                    if (!map[k].from[0] || strcmp(map[k].from, l.iface) == 0)
                        m = &map[k];
                if (!m)
                    continue;
                memset(&f, 0, sizeof(f));
                f.can_id = l.frame.id | (l.frame.extended ? CAN_EFF_FLAG : 0) |
                           (l.frame.rtr ? CAN_RTR_FLAG : 0) | (l.frame.error ? CAN_ERR_FLAG : 0);
                f.len = l.frame.len;
                f.flags = l.frame.fd ? l.frame.fd_flags : 0;
                memcpy(f.data, l.frame.data, l.frame.len);
                if (m->fd >= 0 && write(m->fd, &f, l.frame.fd ? CANFD_MTU : CAN_MTU) >= 0) {
                    sent++;
                } else {
                    /* a full queue (ENOBUFS) or the link down: counted, not retried; the
                     * interface removed and added again: bind a new socket by name */
                    send_err++;
                    if (m->fd < 0 || errno == ENODEV || errno == ENXIO) {
                        if (m->fd >= 0)
                            close(m->fd);
                        m->fd = -1;
                        if (open_can(m, err, sizeof(err)) != 0 && m->fd >= 0) {
                            close(m->fd);
                            m->fd = -1;
                        }
                    }
                }
            } else {
                const char *s = memchr(line, ')', e->len);
                size_t off = s ? (size_t)(s - line) + 1 : 0, n;
                char buf[600];
                while (off < e->len && line[off] == ' ')
                    off++;
                n = e->len - off;
                if (n && line[off + n - 1] == '\r')
                    n--;
                if (n + 2 > sizeof(buf))
                    continue;
                memcpy(buf, line + off, n);
                buf[n++] = '\r';
                buf[n++] = '\n';
                if (write(pty[e->kind], buf, n) != (ssize_t)n)
                    dropped++; /* nobody reading and the pty buffer full */
                else
                    lines++;
            }
        }
        loops++;
    } while (loop);
    if (!quiet) {
        double wall = mono_s() - t_start_wall;
        printf("replayed %ld CAN frames and %ld NMEA lines over %.3f s (log %.3f s at %gx: "
               "%+.3f %%)\n", sent, lines, wall, span / speed, speed,
               span > 0.0 ? (wall - span / speed) / (span / speed) * 100.0 : 0.0);
        if (late || send_err || dropped || skipped)
            printf("  %ld events over 10 ms late (worst %.3f s); %ld frames not sent (transmit "
                   "queue full); %ld lines dropped (pty full); %ld lines without a time skipped\n",
                   late, worst_late, send_err, dropped, skipped);
    }
    rc = 0;
out:
    for (int i = 0; i < n_map; i++)
        if (map[i].fd >= 0)
            close(map[i].fd);
    for (int k = 1; k < 3; k++) {
        if (pty[k] >= 0) {
            tcdrain(pty[k]);
            close(pty[k]);
        }
        if (slave[k] >= 0)
            close(slave[k]);
    }
    if (gps_link && pty[1] >= 0)
        unlink(gps_link);
    if (wind_link && pty[2] >= 0)
        unlink(wind_link);
    for (int k = 0; k < 3; k++)
        free(text[k]);
    free(evs);
    return rc;
}

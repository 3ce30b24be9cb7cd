/* cmd_export: `evtelem export`, a session in another format. */
#include <errno.h>
#include <math.h>
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "commands.h"
#include "export.h"
#include "frameblock.h"
#include "opts.h"

/* A temporary file beside out (same folder, so rename is atomic), with the mode a new file
 * gets from the umask. Returns the stream, or NULL with errno set; tmp receives its name. */
static FILE *open_beside(const char *out, char *tmp, size_t len)
{
    mode_t mask = umask(0);
    FILE *f;
    int fd;

    umask(mask);
    if ((size_t)snprintf(tmp, len, "%s.tmp.XXXXXX", out) >= len) {
        errno = ENAMETOOLONG;
        return NULL;
    }
    if ((fd = mkstemp(tmp)) < 0)
        return NULL;
    if (fchmod(fd, 0666 & ~mask) != 0 || !(f = fdopen(fd, "w"))) {
        int e = errno;
        close(fd);
        unlink(tmp);
        errno = e;
        return NULL;
    }
    return f;
}

/* 1 when out should be replaced by rename: absent or a regular file. */
static int replace_by_rename(const char *out)
{
    struct stat sb;
    return stat(out, &sb) != 0 || S_ISREG(sb.st_mode);
}

struct export_args {
    const char *db, *format, *out;
    int64_t session;
    double from_s, to_s;
    uint32_t keys[256];
    size_t n_keys;
};

/* --id 123,18FF10EF: hex ids as candump writes them (8 digits, or above 7FF: 29 bits) */
static int ids(const struct opt_cmd *c, const struct opt *o, const char *v, void *args)
{
    struct export_args *a = args;
    const char *p = v;
    while (*p) {
        char *end;
        const char *q = p;
        unsigned long id;
        while (*q && *q != ',')
            q++;
        id = strtoul(p, &end, 16);
        if (end != q || q == p || id > 0x1FFFFFFFul || a->n_keys == 256)
            return opt_refuse(c, o, v, "hex ids, comma-separated (123,18FF10EF; at most 256)");
        a->keys[a->n_keys++] = (uint32_t)id | (q - p == 8 || id > 0x7FF ? FB_KEY_EXT : 0u);
        p = *q ? q + 1 : q;
    }
    return 0;
}

#define A struct export_args
static const struct opt opts[] = {
    {"db", 0, OPT_PATH(A, db), "FILE", "the archive"},
    {"session", 0, OPT_INT(A, session), "N",
     "the session, as `evtelem sessions --db FILE` lists them",
     .min = 1, .max = INT64_MAX, .why = "a session id (1, 2, ...)"},
    {"format", 0, OPT_STR(A, format), "FORMAT", "csv, xlsx, comparison, gpx or candump"},
    {NULL, 'o', OPT_PATH(A, out), "FILE", "the output; xlsx needs it", .def = "standard output"},
    {"from", 0, OPT_NUM(A, from_s), "S",
     "candump: the frames from S seconds after the session's start", .lo = -1e9, .hi = 1e9,
     .unit = "s", .def = "its first"},
    {"to", 0, OPT_NUM(A, to_s), "S", "candump: up to S seconds after its start", .lo = -1e9,
     .hi = 1e9, .unit = "s", .def = "its last"},
    {"id", 0, OPT_FN(ids), "ID,...",
     "candump: only these ids (hex, as candump writes them: 3 digits, or 8 for 29 bits)"},
};
#undef A

const struct opt_cmd cmd_export_opts = {
    "export", opts, OPT_N(opts),
    "NAME\n"
    "    evtelem export - write a session of the archive in another format\n\n"
    "SYNOPSIS\n"
    "    evtelem export --db FILE --session N --format csv|xlsx|comparison|gpx [-o FILE]\n"
    "    evtelem export --db FILE --session N --format candump [--from S] [--to S] [--id ID,...]\n"
    "        [-o FILE]\n\n"
    "DESCRIPTION\n"
    "    csv: every aligned sample with the model's outputs beside it. comparison: the\n"
    "    thesis's comparison file at 1 Hz (speed mph, elevation m, distance mi, SOC %,\n"
    "    voltage V, current A, power kW, energy kWh; discharge negative), which evtelem sim\n"
    "    --route and evtelem residual --comparison read back. gpx: the track at 1 Hz.\n"
    "    xlsx: the thesis's Output Results workbook (a results sheet, a time-series sheet);\n"
    "    needs -o. candump: the session's raw frames (ingest --raw, evtelemd's [record] frames)\n"
    "    as a candump -l log, line for line as they were read, which canplayer, evtelem decode\n"
    "    and evtelem ingest read; --from and --to (seconds since the session's start) and --id\n"
    "    choose frames, and only the blocks of frames that hold them are read. Standard output\n"
    "    without -o.\n\n"
    "    -o FILE is written as a temporary file beside it (FILE.tmp.XXXXXX) and renamed\n"
    "    over FILE only once complete: on any failure FILE is left as it was and the\n"
    "    temporary file removed. A FILE that is not a regular file (/dev/stdout, a FIFO)\n"
    "    is written directly.\n\n",
    "EXIT STATUS\n"
    "    0 written, 1 failure (no such session, a refused archive, a write error), 2 usage.\n",
    NULL};

int cmd_export(int argc, char **argv)
{
    struct export_args a = {.from_s = -HUGE_VAL, .to_s = HUGE_VAL};
    const char *db, *fmt, *out;
    int64_t session;
    char err[640], tmp[PATH_MAX + 16];
    FILE *f = stdout;
    int rc, first;

    if ((rc = opts_parse(&cmd_export_opts, argc, argv, &a, &first)) != OPTS_GO_ON)
        return rc;
    db = a.db;
    fmt = a.format;
    out = a.out;
    session = a.session;
    if (!db || session < 1 || !fmt || first < argc) {
        fputs("usage: evtelem export --db FILE --session N --format csv|xlsx|comparison|gpx [-o FILE]\n",
              stderr);
        return 2;
    }
    if (export_exists(db, session, err, sizeof(err)) != 0) {
        fprintf(stderr, "evtelem export: %s\n", err);
        return 1;
    }
    export_warn_state("evtelem export", db, session);
    if (strcmp(fmt, "xlsx") == 0) {
        if (!out) {
            fputs("evtelem export: xlsx needs -o FILE.xlsx\n", stderr);
            return 2;
        }
        /* libxlsxwriter writes the file at the end; a temporary name keeps an old FILE whole */
        if ((size_t)snprintf(tmp, sizeof(tmp), "%s.tmp.xlsx", out) >= sizeof(tmp)) {
            fprintf(stderr, "evtelem export: %s: %s\n", out, strerror(ENAMETOOLONG));
            return 1;
        }
        if (export_xlsx(db, session, tmp, err, sizeof(err)) != 0) {
            unlink(tmp);
            fprintf(stderr, "evtelem export: %s\n", err);
            return 1;
        }
        if (rename(tmp, out) != 0) {
            fprintf(stderr, "evtelem export: %s: %s\n", out, strerror(errno));
            unlink(tmp);
            return 1;
        }
        return 0;
    }
    if (strcmp(fmt, "csv") && strcmp(fmt, "comparison") && strcmp(fmt, "gpx") &&
        strcmp(fmt, "candump")) {
        fprintf(stderr, "evtelem export: --format '%s': csv, xlsx, comparison, gpx or candump\n",
                fmt);
        return 2;
    }
    if ((a.n_keys || isfinite(a.from_s) || isfinite(a.to_s)) && strcmp(fmt, "candump") != 0) {
        fputs("evtelem export: --from, --to and --id go with --format candump\n", stderr);
        return 2;
    }
    tmp[0] = '\0';
    if (out && !(f = replace_by_rename(out) ? open_beside(out, tmp, sizeof(tmp)) : fopen(out, "w"))) {
        fprintf(stderr, "evtelem export: %s: %s\n", out, strerror(errno));
        return 1;
    }
    if (strcmp(fmt, "candump") == 0)
        rc = export_candump(db, session, a.from_s, a.to_s, a.n_keys ? a.keys : NULL, a.n_keys, f,
                            NULL, NULL, err, sizeof(err));
    else
        rc = export_session(db, session,
                            fmt[0] == 'c' && fmt[1] == 's' ? EXPORT_CSV
                            : fmt[0] == 'g'                ? EXPORT_GPX
                                                           : EXPORT_COMPARISON,
                            f, err, sizeof(err));
    if (out ? fclose(f) != 0 : fflush(stdout) != 0) { /* closing writes what is buffered */
        if (rc == 0)
            snprintf(err, sizeof(err), "%s: write failed: %s", out ? out : "stdout", strerror(errno));
        rc = -1;
    }
    if (rc == 0 && tmp[0] && rename(tmp, out) != 0) {
        snprintf(err, sizeof(err), "%s: %s", out, strerror(errno));
        rc = -1;
    }
    if (rc != 0) {
        if (tmp[0])
            unlink(tmp); /* FILE itself was never touched */
        if (out && strncmp(err, "write failed", 12) == 0)
            fprintf(stderr, "evtelem export: %s: %s%s\n", out, err,
                    tmp[0] ? "; the file is left as it was" : "");
        else
            fprintf(stderr, "evtelem export: %s\n", err);
        return 1;
    }
    return 0;
}

/* cmd_export: `evtelem export`, a session in another format. */
#include <errno.h>
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "commands.h"
#include "export.h"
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
};

#define A struct export_args
static const struct opt opts[] = {
    {"db", 0, OPT_PATH(A, db), "FILE", "the archive"},
    {"session", 0, OPT_INT(A, session), "N",
     "the session, as `evtelem sessions --db FILE` lists them",
     .min = 1, .max = INT64_MAX, .why = "a session id (1, 2, ...)"},
    {"format", 0, OPT_STR(A, format), "FORMAT", "csv, xlsx, comparison or gpx"},
    {NULL, 'o', OPT_PATH(A, out), "FILE", "the output; xlsx needs it", .def = "standard output"},
};
#undef A

const struct opt_cmd cmd_export_opts = {
    "export", opts, OPT_N(opts),
    "NAME\n"
    "    evtelem export - write a session of the archive in another format\n\n"
    "SYNOPSIS\n"
    "    evtelem export --db FILE --session N --format csv|xlsx|comparison|gpx [-o FILE]\n\n"
    "DESCRIPTION\n"
    "    csv: every aligned sample with the model's outputs beside it. comparison: the\n"
    "    thesis's comparison file at 1 Hz (speed mph, elevation m, distance mi, SOC %,\n"
    "    voltage V, current A, power kW, energy kWh; discharge negative), which evtelem sim\n"
    "    --route and evtelem residual --comparison read back. gpx: the track at 1 Hz.\n"
    "    xlsx: the thesis's Output Results workbook (a results sheet, a time-series sheet);\n"
    "    needs -o. Standard output without -o.\n\n"
    "    -o FILE is written as a temporary file beside it (FILE.tmp.XXXXXX) and renamed\n"
    "    over FILE only once complete: on any failure FILE is left as it was and the\n"
    "    temporary file removed. A FILE that is not a regular file (/dev/stdout, a FIFO)\n"
    "    is written directly.\n\n",
    "EXIT STATUS\n"
    "    0 written, 1 failure (no such session, a refused archive, a write error), 2 usage.\n",
    NULL};

int cmd_export(int argc, char **argv)
{
    struct export_args a = {0};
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
    if (strcmp(fmt, "csv") && strcmp(fmt, "comparison") && strcmp(fmt, "gpx")) {
        fprintf(stderr, "evtelem export: --format '%s': csv, xlsx, comparison or gpx\n", fmt);
        return 2;
    }
    tmp[0] = '\0';
    if (out && !(f = replace_by_rename(out) ? open_beside(out, tmp, sizeof(tmp)) : fopen(out, "w"))) {
        fprintf(stderr, "evtelem export: %s: %s\n", out, strerror(errno));
        return 1;
    }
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

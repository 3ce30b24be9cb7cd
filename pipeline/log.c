/* log: diagnostics on stderr with an optional journal priority (see log.h). */
#include <errno.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "log.h"

enum { PRI_ERR = 3, PRI_WARNING = 4, PRI_INFO = 6, PRI_DEBUG = 7 };

static char prefix[32];
static int verbose, journal;

/* $JOURNAL_STREAM is "device:inode" of the journal's stream (systemd.exec(5)); it is inherited,
 * so it counts only while stderr is still that very stream. */
static int stderr_is_journal(void)
{
    const char *js = getenv("JOURNAL_STREAM");
    unsigned long long dev, ino;
    struct stat sb;
    return js && sscanf(js, "%llu:%llu", &dev, &ino) == 2 && fstat(2, &sb) == 0 &&
           (unsigned long long)sb.st_dev == dev && (unsigned long long)sb.st_ino == ino;
}

void log_init(const char *p, int v)
{
    snprintf(prefix, sizeof(prefix), "%s", p ? p : "");
    verbose = v;
    journal = stderr_is_journal();
}

int log_verbose(void)
{
    return verbose;
}

/* One line, written with one call so lines from other processes on the stream do not mix;
 * a long message is cut, its line end kept. */
static void vlog(int pri, const char *errstr, const char *fmt, va_list ap)
{
    char line[1024];
    size_t cap = sizeof(line) - 1, n = 0; /* room for the '\n' */
    int k;
    if (journal)
        n += (size_t)snprintf(line, cap + 1, "<%d>", pri);
    if (prefix[0])
        n += (size_t)snprintf(line + n, cap + 1 - n, "%s: ", prefix);
    k = vsnprintf(line + n, cap + 1 - n, fmt, ap);
    n = k < 0 ? n : n + (size_t)k > cap ? cap : n + (size_t)k;
    if (errstr && n < cap) {
        k = snprintf(line + n, cap + 1 - n, ": %s", errstr);
        n = k < 0 ? n : n + (size_t)k > cap ? cap : n + (size_t)k;
    }
    line[n++] = '\n';
    fwrite(line, 1, n, stderr);
    fflush(stderr);
}

#define LOG_BODY(pri, errstr)                                                                      \
    do {                                                                                           \
        va_list ap;                                                                                \
        va_start(ap, fmt);                                                                         \
        vlog(pri, errstr, fmt, ap);                                                                \
        va_end(ap);                                                                                \
    } while (0)

void log_warn(const char *fmt, ...)
{
    const char *e = strerror(errno); /* before anything can change errno */
    LOG_BODY(PRI_WARNING, e);
}

void log_warnx(const char *fmt, ...)
{
    LOG_BODY(PRI_WARNING, NULL);
}

void log_info(const char *fmt, ...)
{
    LOG_BODY(PRI_INFO, NULL);
}

void log_debug(const char *fmt, ...)
{
    if (verbose)
        LOG_BODY(PRI_DEBUG, NULL);
}

void fatal(const char *fmt, ...)
{
    const char *e = strerror(errno);
    LOG_BODY(PRI_ERR, e);
    exit(1);
}

void fatalx(const char *fmt, ...)
{
    LOG_BODY(PRI_ERR, NULL);
    exit(1);
}

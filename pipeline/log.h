/* log: the one diagnostics interface of the daemon and of the pipeline's I/O code (OpenBSD
 * ntpd's log.h): one line per message on stderr, "<prefix>: <message>".
 *
 *   log_warn   something failed; ": <strerror(errno)>" is appended
 *   log_warnx  something failed (the message says why)
 *   log_info   what the operator should know (connected, stopping, counts at exit)
 *   log_debug  only with log_init(..., verbose 1) (evtelemd -v): every event
 *   fatal, fatalx  as log_warn, log_warnx, then exit(1): setup that cannot go on
 *
 * Under systemd (stderr is the journal: $JOURNAL_STREAM names it) each line starts with its
 * syslog priority, "<4>" for a warning, so `journalctl -p warning` finds them (sd-daemon(3)).
 * Without log_init nothing is prefixed and debug is off (the `evtelem` command's default).
 * Messages of the per-frame path are counted (source stats), never logged. One thread. */
#ifndef EVTELEM_LOG_H
#define EVTELEM_LOG_H

/* prefix: "evtelemd" (copied; NULL or "" = none); verbose 1 turns log_debug on. */
void log_init(const char *prefix, int verbose);
int log_verbose(void);

void log_warn(const char *fmt, ...) __attribute__((format(printf, 1, 2)));
void log_warnx(const char *fmt, ...) __attribute__((format(printf, 1, 2)));
void log_info(const char *fmt, ...) __attribute__((format(printf, 1, 2)));
void log_debug(const char *fmt, ...) __attribute__((format(printf, 1, 2)));
_Noreturn void fatal(const char *fmt, ...) __attribute__((format(printf, 1, 2)));
_Noreturn void fatalx(const char *fmt, ...) __attribute__((format(printf, 1, 2)));

#endif

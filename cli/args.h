/* args: option values the subcommands share, checked one way. */
#ifndef EVTELEM_ARGS_H
#define EVTELEM_ARGS_H

#include <stddef.h>

/* Parses a broker address "HOST[:PORT]" (port 1883 if omitted; 1 to 65535, digits only) into
 * host (a copy, at most host_len - 1 bytes) and *port. Returns 0, or -1 after printing
 * "evtelem CMD: --OPT 'ARG': why" to stderr (an empty host, a bad port, a host too long). */
int args_host_port(const char *cmd, const char *opt, const char *arg, char *host,
                   size_t host_len, int *port);

/* Reads a secret (a password) from the file path given as --OPT: its first line, without the
 * line end, into buf (at most len - 1 bytes, NUL-terminated). The file must be a regular file
 * that neither its group nor others may read, write or run (mode 0600 or stricter, as libpq
 * wants of ~/.pgpass), so that a secret kept in a file is kept from the other users too.
 * Returns 0, or -1 after printing "evtelem CMD: --OPT 'PATH': why" to stderr (cannot be
 * opened, not a file, its mode, empty, longer than len - 1, a NUL byte). Example: a file
 * "s3cret\n", mode 0600, gives "s3cret". */
int args_secret_file(const char *cmd, const char *opt, const char *path, char *buf, size_t len);

#endif

/* args: option values the subcommands share, checked one way. */
#ifndef EVTELEM_ARGS_H
#define EVTELEM_ARGS_H

#include <stddef.h>

/* Parses a broker address "HOST[:PORT]" (port 1883 if omitted; 1 to 65535, digits only) into
 * host (a copy, at most host_len - 1 bytes) and *port. Returns 0, or -1 after printing
 * "evtelem CMD: --OPT 'ARG': why" to stderr (an empty host, a bad port, a host too long). */
int args_host_port(const char *cmd, const char *opt, const char *arg, char *host,
                   size_t host_len, int *port);

#endif

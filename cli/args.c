/* args: option values the subcommands share (see args.h). */
#include "args.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

int args_host_port(const char *cmd, const char *opt, const char *arg, char *host,
                   size_t host_len, int *port)
{
    const char *colon = strrchr(arg, ':');
    size_t n = colon ? (size_t)(colon - arg) : strlen(arg);
    long p = 1883;

    if (colon) {
        char *end;
        p = strtol(colon + 1, &end, 10);
        /* digits only: strtol would take " 1883", "+1883" */
        if (colon[1] < '0' || colon[1] > '9' || *end || p < 1 || p > 65535) {
            fprintf(stderr, "evtelem %s: --%s '%s': the port must be 1 to 65535 (HOST:PORT)\n",
                    cmd, opt, arg);
            return -1;
        }
    }
    if (n == 0 || n >= host_len) {
        fprintf(stderr, "evtelem %s: --%s '%s': %s (HOST:PORT)\n", cmd, opt, arg,
                n ? "the host name is too long" : "no host");
        return -1;
    }
    memcpy(host, arg, n);
    host[n] = '\0';
    *port = (int)p;
    return 0;
}

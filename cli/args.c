/* args: option values the subcommands share (see args.h). */
#include "args.h"

#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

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

static int secret_refused(const char *cmd, const char *opt, const char *path, const char *why,
                          char *buf, size_t len)
{
    memset(buf, 0, len);
    fprintf(stderr, "evtelem %s: --%s '%s': %s\n", cmd, opt, path, why);
    return -1;
}

int args_secret_file(const char *cmd, const char *opt, const char *path, char *buf, size_t len)
{
    struct stat st;
    char why[160];
    size_t got = 0, k;
    int fd = open(path, O_RDONLY | O_CLOEXEC | O_NOCTTY);

    if (len < 2)
        return secret_refused(cmd, opt, path, "no room for it", buf, len);
    if (fd < 0)
        return secret_refused(cmd, opt, path, strerror(errno), buf, len);
    if (fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
        close(fd);
        return secret_refused(cmd, opt, path, "not a file", buf, len);
    }
    if (st.st_mode & (S_IRWXG | S_IRWXO)) {
        close(fd);
        snprintf(why, sizeof(why), "mode %04o lets other users at the password: chmod 600 it",
                 (unsigned)(st.st_mode & 07777));
        return secret_refused(cmd, opt, path, why, buf, len);
    }
    while (got < len) {
        ssize_t n = read(fd, buf + got, len - got);
        if (n < 0 && errno == EINTR)
            continue;
        if (n < 0) {
            snprintf(why, sizeof(why), "%s", strerror(errno));
            close(fd);
            return secret_refused(cmd, opt, path, why, buf, len);
        }
        if (n == 0)
            break;
        got += (size_t)n;
    }
    close(fd);
    for (k = 0; k < got && buf[k] != '\n' && buf[k] != '\r'; k++)
        if (buf[k] == '\0')
            return secret_refused(cmd, opt, path, "a NUL byte in the password", buf, len);
    if (k >= len) {
        snprintf(why, sizeof(why), "the password is longer than %zu bytes", len - 1);
        return secret_refused(cmd, opt, path, why, buf, len);
    }
    if (k == 0)
        return secret_refused(cmd, opt, path, "no password on its first line", buf, len);
    memset(buf + k, 0, len - k); /* the rest of the file too: only the first line is kept */
    return 0;
}

/* test_record_full: the recording's last buffered second, written by fclose at shutdown, on a
 * filesystem that is full by then. record_close must return -1 (and log the file with its
 * errno; test_record_full.sh reads the log): before, it ignored fclose and the recording was
 * cut without a word. Usage: test_record_full DIR [compress] (an empty folder on a small
 * filesystem; compress: the logs as zstd streams). */
#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <string.h>
#include <unistd.h>

#include "log.h"
#include "record.h"

int main(int argc, char **argv)
{
    char err[512], filler[600], block[4096];
    struct recorder *r;
    cd_frame f;
    long filled = 0;
    int fd;

    if (argc != 2 && argc != 3) {
        fputs("usage: test_record_full DIR [compress]\n", stderr);
        return 2;
    }
    log_init("test_record_full", 0);
    if (!(r = record_open(argv[1], "run", "vw-beetle", NULL, argc > 2, err, sizeof(err)))) {
        fprintf(stderr, "FAIL: record_open: %s\n", err);
        return 1;
    }
    /* the disk fills up while the daemon runs */
    snprintf(filler, sizeof(filler), "%s/filler", argv[1]);
    memset(block, 'x', sizeof(block));
    fd = open(filler, O_WRONLY | O_CREAT | O_TRUNC, 0600);
    if (fd < 0) {
        perror(filler);
        return 1;
    }
    for (;;) {
        ssize_t w = write(fd, block, sizeof(block));
        if (w <= 0)
            break;
        filled += w;
    }
    if (errno != ENOSPC) {
        fprintf(stderr, "FAIL: filling %s stopped with %s, not ENOSPC\n", argv[1], strerror(errno));
        return 1;
    }
    close(fd);
    /* under a second of data: it sits in stdio's buffer until fclose */
    memset(&f, 0, sizeof(f));
    f.id = 0x123;
    f.len = 8;
    for (int i = 0; i < 20; i++)
        record_frame(r, 100.0 + i * 0.01, "can0", &f);
    record_line(r, "gps", 100.5, "$GPRMC,000000.00,A,3857.0,N,09514.0,W,10.0,90.0,010124,,,A*00");
    if (record_close(r) != -1) {
        fprintf(stderr, "FAIL: record_close returned 0 on a full filesystem (%ld bytes of filler)\n",
                filled);
        return 1;
    }
    fprintf(stderr, "record_close on a full filesystem: -1 (%ld bytes of filler)\n", filled);
    return 0;
}

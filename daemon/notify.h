/* notify: the systemd notification protocol (sd_notify(3)): one datagram to $NOTIFY_SOCKET.
 * Written here because it is a dozen lines; without systemd it does nothing. */
#ifndef EVTELEM_NOTIFY_H
#define EVTELEM_NOTIFY_H

/* Sends state ("READY=1", "WATCHDOG=1", "STOPPING=1", "STATUS=..."). Returns 0 when sent,
 * 1 when not under systemd, -1 on error. */
int notify_send(const char *state);

/* The watchdog interval the service manager asked for (WATCHDOG_USEC, for this pid), in
 * seconds, or 0. */
double notify_watchdog_s(void);

#endif

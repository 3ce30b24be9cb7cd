#!/usr/bin/env python3
"""A fake anemometer for the UML fault test: a pty whose slave is linked at LINK, one MWV line
every 0.5 s. On SIGUSR1 it "unplugs": closes the pty and, 1 s later, creates a new one at the
same link (a USB serial adapter pulled out and put back). SIGTERM ends it."""
import os, pty, signal, sys, time, tty

link = sys.argv[1]
state = {"replug": False, "stop": False}
signal.signal(signal.SIGUSR1, lambda *a: state.update(replug=True))
signal.signal(signal.SIGTERM, lambda *a: state.update(stop=True))

def nmea(body):
    c = 0
    for ch in body:
        c ^= ord(ch)
    return "$%s*%02X\r\n" % (body, c)

def plug():
    m, s = pty.openpty()
    tty.setraw(s)
    name = os.ttyname(s)
    os.close(s)                      # the reader opens it by the link
    tmp = link + ".new"
    if os.path.lexists(tmp):
        os.unlink(tmp)
    os.symlink(name, tmp)
    os.replace(tmp, link)
    os.set_blocking(m, False)
    return m

m = plug()
k = 0
while not state["stop"]:
    if state["replug"]:
        state["replug"] = False
        os.close(m)
        os.unlink(link)
        time.sleep(1.0)
        m = plug()
    k += 1
    try:
        os.write(m, nmea("WIMWV,%.1f,T,%.2f,M,A" % (90.0 + k % 7, 3.0 + (k % 5) * 0.1)).encode())
    except OSError:
        pass                         # nobody has the slave open yet
    time.sleep(0.5)

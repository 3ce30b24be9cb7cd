#!/usr/bin/env python3
"""make_fuzzlog.py OUT SEED [N]: a candump -l log of N random frames (default 20,000) written
line by line from candump's grammar, not from evtelem's code: classic frames of 0-8 bytes,
RTR with and without a length, 29-bit ids, CAN FD of every FD length with BRS and ESI flags,
error frames, classic DLCs 9-15 written "_X", six or nine fraction digits, padded and unpadded
seconds, one to three spaces before the interface, 20 interfaces (more than a block holds),
directions R and T, times that go back, equal times, gaps longer than a block's 2 s, and
bursts of more than 256 ids. For tests/cli/test_raw.sh: every line is canonical (upper-case
hex, no separators), so the archive must give the file back byte for byte."""
import random
import sys

out, seed = sys.argv[1], int(sys.argv[2])
n = int(sys.argv[3]) if len(sys.argv) > 3 else 20000
r = random.Random(seed)
FD_LENS = [0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64]
ifaces = ["can0", "can1", "vcan0"] + ["x%d" % i for i in range(17)] + ["sixteen-chars-ab"]
ids = [r.randrange(0x800) for _ in range(40)] + [r.randrange(1 << 29) for _ in range(20)]
t_us = 1600000000 * 10**6
lines = []
for i in range(n):
    # time: mostly forward by 0-2 ms, sometimes equal, back, or a jump over a block's bound
    k = r.random()
    if k < 0.02:
        t_us -= r.randrange(1, 5000)
    elif k < 0.03:
        t_us += r.randrange(2 * 10**6, 5 * 10**6)
    elif k > 0.1:
        t_us += r.randrange(0, 2000)
    nine = r.random() < 0.1
    frac = "%06d" % (t_us % 10**6) if not nine else "%09d" % ((t_us % 10**6) * 1000 + r.randrange(1000))
    sec = t_us // 10**6
    secs = "%010d" % sec if r.random() < 0.9 else "%d" % sec
    stamp = "(%s.%s)%s" % (secs, frac, " " * r.choice([1, 1, 1, 2, 3]))
    iface = r.choice(ifaces[:3]) if r.random() < 0.9 else r.choice(ifaces)
    burst = 300 <= i % 5000 < 900  # a stretch of many distinct ids (a block's index in 2 bytes)
    ident = r.randrange(0x800) if burst else r.choice(ids)
    ext = ident >= 0x800 or (burst and r.random() < 0.3)
    if burst and ext:
        ident = r.randrange(1 << 29)
    idtxt = "%08X" % ident if ext else "%03X" % ident
    kind = r.random()
    if kind < 0.6:
        m = r.randrange(9)
        frame = "%s#%s" % (idtxt, bytes(r.randrange(256) for _ in range(m)).hex().upper())
        if m == 8 and r.random() < 0.1:
            frame += "_%X" % r.randrange(9, 16)
    elif kind < 0.7:
        frame = "%s#R" % idtxt + (str(r.randrange(1, 9)) if r.random() < 0.5 else "")  # ("R0": never written)
    elif kind < 0.95:
        m = r.choice(FD_LENS)
        flags = r.randrange(4)  # BRS 1, ESI 2
        frame = "%s##%X%s" % (idtxt, flags, bytes(r.randrange(256) for _ in range(m)).hex().upper())
    else:  # an error frame: CAN_ERR_FLAG with an error class, 8 data bytes
        frame = "%08X#%s" % (0x20000000 | r.randrange(1, 0x200), bytes(r.randrange(256) for _ in range(8)).hex().upper())
    d = r.random()
    direction = " R" if d < 0.05 else " T" if d < 0.1 else ""
    lines.append("%s%s %s%s\n" % (stamp, iface, frame, direction))
with open(out, "w") as f:
    f.writelines(lines)

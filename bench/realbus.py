#!/usr/bin/python3
"""realbus.py OUT.log [SECONDS [SEED]]: a candump -l log that looks like a real car's bus, for
bench/raw.sh (issue 22): what a raw-frame store must compress.

The messages of two real DBCs (bench/data: opendbc's VW MQB and Tesla CAN, MIT), each sent
periodically at its own rate (10 ms to 1 s, jittered by 0.2 ms), their signals encoded through
the DBC by Debian's python3-canmatrix: counters that count, checksums over the other bytes,
physical signals that vary slowly (a random walk within their range, on their factor's grid),
flags that flip now and then; a few event-driven ids at random times; three ids of random
payload (what a benchmark's usual bus is all of). About 2,000 frames a second in all (a busy
500 kbit/s bus). Run with /usr/bin/python3, which has canmatrix."""
import math
import os
import random
import re
import sys

import canmatrix.formats

out = sys.argv[1]
seconds = float(sys.argv[2]) if len(sys.argv) > 2 else 600.0
rnd = random.Random(int(sys.argv[3]) if len(sys.argv) > 3 else 22)
here = os.path.dirname(os.path.abspath(__file__))
T0 = 1700000000.0

frames = []
for name in ("vw_mqb.dbc", "tesla_can.dbc"):
    db = canmatrix.formats.loadp_flat(os.path.join(here, "data", name))
    frames += [f for f in db.frames if f.size and f.signals and f.size <= 8]
rnd.shuffle(frames)
frames = frames[:90]

periods = [0.01] * 6 + [0.02] * 14 + [0.05] * 20 + [0.1] * 25 + [0.2] * 10 + [0.5] * 8 + [1.0] * 7


class Msg:
    def __init__(self, f, period):
        self.f = f
        self.period = period
        self.state = {}
        for s in f.signals:
            lo, hi = float(s.min), float(s.max)
            if hi <= lo:
                lo, hi = 0.0, float(2 ** min(s.size, 16) - 1) * float(s.factor) + float(s.offset)
            self.state[s.name] = [lo, hi, rnd.uniform(lo, lo + 0.3 * (hi - lo))]
        self.counter = 0

    def payload(self):
        values = {}
        for s in self.f.signals:
            lo, hi, v = self.state[s.name]
            n = s.name.upper()
            if re.search("CHECKSUM|CRC|CHKSM", n):
                values[s.name] = 0
                continue
            if re.search("COUNTER|CNT|ZAEHLER|ALIVE", n):
                values[s.name] = self.counter % (2 ** min(s.size, 8))
                continue
            if s.size == 1:
                if rnd.random() < 0.002:
                    v = 1.0 - round(v)
                values[s.name] = round(v) & 1
                self.state[s.name][2] = v
                continue
            v = min(hi, max(lo, v + rnd.gauss(0.0, 0.002 * (hi - lo))))
            self.state[s.name][2] = v
            q = float(s.factor) or 1.0
            values[s.name] = round((v - float(s.offset)) / q) * q + float(s.offset)
        self.counter += 1
        try:
            data = bytearray(self.f.encode(values))
        except Exception:
            data = bytearray(self.f.size)
        for s in self.f.signals:  # the checksum: an xor of the other bytes, in its byte
            if re.search("CHECKSUM|CRC|CHKSM", s.name.upper()) and s.size == 8 and s.start_bit % 8 == 0:
                b = s.start_bit // 8
                if b < len(data):
                    x = 0
                    for i, c in enumerate(data):
                        if i != b:
                            x ^= c
                    data[b] = x
        return bytes(data)


msgs = [Msg(f, periods[i % len(periods)]) for i, f in enumerate(frames)]
events = msgs[-5:]  # event-driven: at random times, about twice a second each
periodic = msgs[:-5]
lines = []
for m in periodic:
    t = rnd.uniform(0, m.period)
    while t < seconds:
        lines.append((t + rnd.uniform(-0.0002, 0.0002), m))
        t += m.period
for m in events:
    t = rnd.expovariate(2.0)
    while t < seconds:
        lines.append((t, m))
        t += rnd.expovariate(2.0)
noise = [0x7A0, 0x7A1, 0x7A2]  # random payload
for k, i in enumerate(noise):
    t = k * 0.003
    while t < seconds:
        lines.append((t, i))
        t += 0.1
lines.sort(key=lambda x: x[0])
with open(out, "w") as fo:
    for t, m in lines:
        if isinstance(m, int):
            cid, data = m, bytes(rnd.getrandbits(8) for _ in range(8))
            ext = False
        else:
            cid, data, ext = m.f.arbitration_id.id, m.payload(), m.f.arbitration_id.extended
        tt = max(0.0, t) + T0
        fo.write("(%.6f) can0 %s#%s\n" % (tt, ("%08X" if ext else "%03X") % cid, data.hex().upper()))
print("%d frames, %d ids, %.0f frames/s" % (len(lines), len(msgs) + len(noise), len(lines) / seconds))

#!/usr/bin/env python3
"""make_drive: a measured drive as a drive table (CSV), from a simulation written here, not
evtelem's: the car of tests/cli/loop_car.ini (road load a + b v + c v^2, transmission 0.97,
motor 0.9, Eq. 19 regen 0.3, 300 W of accessories, a 114.3 Ah pack (40 kWh at 350 V) without
resistance whose SOC counts the current's charge) over a
seeded stop-and-go route with hills, plus hidden effects.

  make_drive.py OUT.csv [--seed N] [--duration S] [--accessory KW] [--mass KG]
                [--heater KW --heater-on S] [--soc-only] [--zero-power] [--kmh] [--extra]
                [--gaps] [--irregular]

--soc-only drops the power columns; --zero-power writes them as zeros (a logger's columns);
--kmh writes speed_kmh; --extra adds columns outside the vocabulary; --gaps removes two
stretches of rows (60 s and 90 s); --irregular writes rows at 0.5 s with jitter."""
import argparse
import math
import random


def route(rng, n):
    v = []
    while len(v) < n:
        target = 22 + 8 * rng.random() if rng.random() < 0.35 else 8 + 9 * rng.random()
        acc, dec = 0.6 + 0.9 * rng.random(), 1.0 + 1.5 * rng.random()
        v += [0.0] * (5 + int(25 * rng.random()))
        s = 0.0
        while s < target:
            s = min(target, s + acc)
            v.append(s)
        v += [target + 0.3 * math.sin(0.05 * i) for i in range(30 + int(240 * rng.random()))]
        while s > 0:
            s = max(0.0, s - dec)
            v.append(s)
    v = v[:n]
    cap = 0.0
    for k in range(n - 1, 0, -1):  # end at rest
        if v[k] <= cap:
            break
        v[k] = cap
        cap += 2.0
    l1, l2 = 900 + 600 * rng.random(), 3000 + 3000 * rng.random()
    p1, p2 = 6.28 * rng.random(), 6.28 * rng.random()
    x, z = 0.0, []
    for i in range(n):
        if i:
            x += 0.5 * (v[i - 1] + v[i])
        z.append(250 + 0.025 * l1 / 6.28 * math.sin(6.28 * x / l1 + p1)
                 + 0.02 * l2 / 6.28 * math.sin(6.28 * x / l2 + p2))
    return v, z


def drive(v, z, a):
    """Battery power [W] and SOC of the car, second by second (forces at the mean speed)."""
    m = 1500.0 + a.mass
    p, soc = [0.0], [0.9]
    for i in range(1, len(v)):
        vm = 0.5 * (v[i - 1] + v[i])
        f = m * (v[i] - v[i - 1])
        if vm > 0:
            th = math.atan((z[i] - z[i - 1]) / vm)
            f += m * 9.81 * math.sin(th) + 150.0 * m / 1500.0 * math.cos(th) + 2.0 * vm
        f += 0.4 * vm * vm
        pw = f * vm
        pb = pw / (0.97 * 0.9) if pw >= 0 else 0.3 * pw
        acc = 0.3 + a.accessory + (a.heater if i > a.heater_on else 0.0)
        pb += acc * 1000.0
        p.append(pb)
        # the charge the current carries at the pack's terminal voltage, against 40 kWh / 350 V
        soc.append(soc[-1] - pb / volts(i) / (40000.0 / 350.0 * 3600.0))
    return p, soc


def volts(i):
    """The terminal voltage a logger would show (within a volt of the nominal 350 V)."""
    return 350.0 + 0.5 * math.sin(i / 50.0)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--duration", type=int, default=2400)
    ap.add_argument("--accessory", type=float, default=0.0)
    ap.add_argument("--mass", type=float, default=0.0)
    ap.add_argument("--heater", type=float, default=0.0)
    ap.add_argument("--heater-on", type=float, default=1e9)
    ap.add_argument("--soc-only", action="store_true")
    ap.add_argument("--zero-power", action="store_true")
    ap.add_argument("--kmh", action="store_true")
    ap.add_argument("--extra", action="store_true")
    ap.add_argument("--gaps", action="store_true")
    ap.add_argument("--irregular", action="store_true")
    a = ap.parse_args()
    rng = random.Random(a.seed)
    v, z = route(rng, a.duration)
    p, soc = drive(v, z, a)
    noise = random.Random(a.seed + 1000)
    cols = ["t_s", "speed_kmh" if a.kmh else "speed_mps", "elevation_m"]
    if not a.soc_only:
        cols += ["pack_v", "pack_a", "power_kw"]
    cols += ["soc_pct"]
    if a.extra:
        cols = ["date"] + cols + ["comment"]
    with open(a.out, "w") as f:
        f.write(",".join(cols) + "\n")
        for i in range(a.duration):
            if a.gaps and (600 <= i < 660 or 1500 <= i < 1590):
                continue
            sp = max(0.0, v[i] + 0.05 * noise.gauss(0, 1)) if v[i] > 0 else 0.0
            pw = p[i] * (1 + 0.02 * noise.gauss(0, 1)) + 100 * noise.gauss(0, 1)
            u = volts(i)
            row = {"t_s": "%d" % i, "speed_mps": "%.3f" % sp, "speed_kmh": "%.3f" % (sp * 3.6),
                   "elevation_m": "%d" % math.floor(z[i] + 0.5),
                   "pack_v": "0" if a.zero_power else "%.2f" % u,
                   "pack_a": "0" if a.zero_power else "%.3f" % (pw / u),
                   "power_kw": "0" if a.zero_power else "%.4f" % (pw / 1000.0),
                   "soc_pct": "%.1f" % (math.floor(soc[i] * 1000 + 0.5) / 10.0),
                   "date": "03/29/2021", "comment": "x"}
            times = [i + 0.2 * noise.random(), i + 0.5 + 0.2 * noise.random()] if a.irregular else [i]
            for t in times:
                row["t_s"] = "%.3f" % t if a.irregular else "%d" % t
                f.write(",".join(row[c] for c in cols) + "\n")


if __name__ == "__main__":
    main()

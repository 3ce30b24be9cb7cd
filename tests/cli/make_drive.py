#!/usr/bin/env python3
"""make_drive: a measured drive as a drive table (CSV), from a simulation written here, not
evtelem's: the car of tests/cli/loop_car.ini (road load a + b v + c v^2, transmission 0.97,
motor 0.9, Eq. 19 regen 0.3, 300 W of accessories, a 114.3 Ah pack (40 kWh at 350 V) without
resistance whose SOC counts the current's charge) over a
seeded stop-and-go route with hills, plus hidden effects.

  make_drive.py OUT.csv [--seed N] [--duration S] [--accessory KW] [--mass KG]
                [--heater KW --heater-on S [--heater-off S]] [--soc-only] [--zero-power] [--kmh] [--extra]
                [--gaps] [--irregular] [--wind MPS] [--air-temp C] [--climate KW_PER_K]
                [--set-temp C] [--cabin-temp C] [--climate-off-from S] [--aux-col NAME]
                [--rename OLD=NEW]... [--peukert K]

--soc-only drops the power columns; --zero-power writes them as zeros (a logger's columns);
--kmh writes speed_kmh; --extra adds columns outside the vocabulary; --gaps removes two
stretches of rows (60 s and 90 s); --irregular writes rows at 0.5 s with jitter.
The day's conditions (issue 21): --wind blows along the travel all drive (+ against: the
drag is c (v + w)|v + w|); --air-temp writes air_temp_c (the day's ambient, drifting by a
kelvin over the drive); --climate draws KW_PER_K per kelvin of |set - air| (--set-temp,
default 21; --cabin-temp logs cabin_temp_c and the load follows |cabin - air| instead);
--climate-off-from logs climate_on, 0 from then on, and the load stops. With an ambient the
drag follows the day's air density (dry air at 101.325 kPa; 1.2 kg/m3 otherwise). --aux-col logs the
accessories' whole draw in W under that name (a logger's DC-DC channel); --rename renames a
written column (a logger's own names). --peukert K counts the SOC by Peukert's law."""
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


def air_temp(a, i):
    """The day's ambient at second i: the given temperature, drifting by a kelvin."""
    return a.air_temp + 0.5 * math.sin(i / 600.0)


def rho(a, i):
    """The air's density [kg/m3]: the profile's 1.2, or the day's at 101.325 kPa (dry air)."""
    if a.air_temp is None:
        return 1.2
    return 101325.0 / (287.05 * (air_temp(a, i) + 273.15))


def climate_kw(a, i):
    """The climate system's draw at second i: KW_PER_K per kelvin of |cabin or set - air|."""
    if a.air_temp is None or not a.climate or i >= a.climate_off_from:
        return 0.0
    ref = a.cabin_temp if a.cabin_temp is not None else a.set_temp
    return a.climate * abs(ref - air_temp(a, i))


def drive(v, z, a):
    """Battery power [W] and SOC of the car, second by second (forces at the mean speed)."""
    m = 1500.0 + a.mass
    p, soc, aux = [0.0], [0.9], [300.0]
    for i in range(1, len(v)):
        vm = 0.5 * (v[i - 1] + v[i])
        f = m * (v[i] - v[i - 1])
        if vm > 0:
            th = math.atan((z[i] - z[i - 1]) / vm)
            f += m * 9.81 * math.sin(th) + 150.0 * m / 1500.0 * math.cos(th) + 2.0 * vm
        va = vm + a.wind  # the air against the car
        f += 0.4 * rho(a, i) / 1.2 * va * abs(va)
        pw = f * vm
        pb = pw / (0.97 * 0.9) if pw >= 0 else 0.3 * pw
        heat = a.heater if a.heater_on < i <= a.heater_off else 0.0
        acc = 0.3 + a.accessory + heat + climate_kw(a, i)
        aux.append(acc * 1000.0)
        pb += acc * 1000.0
        p.append(pb)
        # the charge the current carries at the pack's terminal voltage, against 40 kWh / 350 V;
        # with --peukert K, Peukert's law (thesis ch. 3): I^K (I in A, over 1 A) against the
        # capacity at 1 A, 20 h x (C20 / 20 h)^K; charge counts as it is
        amps, c20 = pb / volts(i), 40000.0 / 350.0
        if a.peukert != 1.0:
            cr = (amps ** a.peukert if amps > 0 else amps) / 3600.0
            soc.append(soc[-1] - cr / (20.0 * (c20 / 20.0) ** a.peukert))
        else:
            soc.append(soc[-1] - amps / (c20 * 3600.0))
    return p, soc, aux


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
    ap.add_argument("--heater-off", type=float, default=1e12)
    ap.add_argument("--soc-only", action="store_true")
    ap.add_argument("--zero-power", action="store_true")
    ap.add_argument("--kmh", action="store_true")
    ap.add_argument("--extra", action="store_true")
    ap.add_argument("--gaps", action="store_true")
    ap.add_argument("--irregular", action="store_true")
    ap.add_argument("--wind", type=float, default=0.0)
    ap.add_argument("--peukert", type=float, default=1.0)
    ap.add_argument("--air-temp", type=float, default=None)
    ap.add_argument("--climate", type=float, default=0.0)
    ap.add_argument("--set-temp", type=float, default=21.0)
    ap.add_argument("--cabin-temp", type=float, default=None)
    ap.add_argument("--climate-off-from", type=float, default=None)
    ap.add_argument("--aux-col", default=None)
    ap.add_argument("--rename", action="append", default=[])
    a = ap.parse_args()
    logs_on = a.climate_off_from is not None
    if not logs_on:
        a.climate_off_from = 1e12
    rng = random.Random(a.seed)
    v, z = route(rng, a.duration)
    p, soc, aux = drive(v, z, a)
    noise = random.Random(a.seed + 1000)
    cols = ["t_s", "speed_kmh" if a.kmh else "speed_mps", "elevation_m"]
    if not a.soc_only:
        cols += ["pack_v", "pack_a", "power_kw"]
    cols += ["soc_pct"]
    if a.air_temp is not None:
        cols += ["air_temp_c"]
    if a.cabin_temp is not None:
        cols += ["cabin_temp_c"]
    if logs_on:
        cols += ["climate_on"]
    if a.aux_col:
        cols += ["aux_w"]
    if a.extra:
        cols = ["date"] + cols + ["comment"]
    names = dict(kv.split("=", 1) for kv in a.rename)
    if a.aux_col:
        names["aux_w"] = a.aux_col
    with open(a.out, "w") as f:
        f.write(",".join(names.get(c, c) for c in cols) + "\n")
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
                   "date": "03/29/2021", "comment": "x",
                   "air_temp_c": "%.1f" % air_temp(a, i) if a.air_temp is not None else "",
                   "cabin_temp_c": "%.1f" % a.cabin_temp if a.cabin_temp is not None else "",
                   "climate_on": "1" if i < a.climate_off_from else "0",
                   "aux_w": "%.0f" % (aux[i] * (1 + 0.02 * noise.gauss(0, 1)))
                   if a.aux_col else ""}
            times = [i + 0.2 * noise.random(), i + 0.5 + 0.2 * noise.random()] if a.irregular else [i]
            for t in times:
                row["t_s"] = "%.3f" % t if a.irregular else "%d" % t
                f.write(",".join(row[c] for c in cols) + "\n")


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""make_realbus.py OUT_DIR: a bundle shaped like a real EV's own bus (issue 19), written
without any of evtelem's code, with the figures an independent reader expects.

Like the Formula Student capture (docs/decoders.md, shared/notes): 29-bit ids and Intel
signals; a wheel-speed message at about 30 Hz (0.04 km/h a bit); the BMS's SOC at 1 Hz that
reads 0 until the BMS wakes; inverter DC volts and amps at about 20 Hz, silent while the HV
is off; no GPS; frames whose DLC differs from the DBC's; a motor rpm message with some frames
outside the range the DBC declares.

Writes OUT_DIR/{can.log, car.dbc, car.map, bundle.ini} and OUT_DIR/expect.json with:
distance_km (the wheel speed integrated by the trapezoid rule between frames), energy_kwh
(V x I integrated the same way, between frames at most 1 s apart), soc_pct (the BMS's reading
once awake), rpm_out_of_range (frames whose MotorRPM is above the DBC's 20000), dlc_mismatch
(frames of a DBC message with another length)."""
import json
import math
import os
import random
import sys

out = sys.argv[1]
os.makedirs(out, exist_ok=True)
rnd = random.Random(19)
T0 = 1700000000.0

DBC = """VERSION ""
NS_ :
BS_:
BU_: BMS INV VCU

BO_ 2180972801 WHEEL_SPEED: 8 VCU
 SG_ VehicleSpeed : 0|16@1+ (0.04,0) [0|300] "km/h" INV
 SG_ WheelFL : 16|16@1+ (0.04,0) [0|300] "km/h" INV

BO_ 2566869221 BMS_STATUS: 8 BMS
 SG_ SOC : 0|8@1+ (0.5,0) [0|100] "%" VCU
 SG_ CellMaxV : 8|16@1+ (0.001,0) [0|5] "V" VCU

BO_ 2566852847 INVERTER_DC: 8 INV
 SG_ DcVoltage : 0|16@1+ (0.1,0) [0|1000] "V" VCU
 SG_ DcCurrent : 16|16@1- (0.1,0) [-3000|3000] "A" VCU

BO_ 2566853103 MOTOR: 8 INV
 SG_ MotorRPM : 0|16@1+ (1,0) [0|20000] "rpm" VCU
 SG_ MotorTemp : 16|8@1+ (1,-40) [-40|215] "degC" VCU
"""
MAP = """[signals]
pack_voltage_v = INVERTER_DC.DcVoltage
pack_current_a = INVERTER_DC.DcCurrent
speed_kmh      = WHEEL_SPEED.VehicleSpeed
soc_pct        = BMS_STATUS.SOC
motor_rpm      = MOTOR.MotorRPM
motor_temp_c   = MOTOR.MotorTemp
"""
IDS = {"WHEEL_SPEED": 0x01FF0101, "BMS": 0x18FF50E5, "INV": 0x18FF10EF, "MOTOR": 0x18FF11EF}


def speed_kmh(t):
    """The car: parked with the HV off to 20 s, a drive to 100 s, parked (HV off) to 130 s, a
    second drive to 190 s, parked to 200 s."""
    for a, b in ((20.0, 100.0), (130.0, 190.0)):
        if a <= t <= b:
            x = (t - a) / (b - a)
            return 60.0 * math.sin(math.pi * x) ** 2
    return 0.0


def hv_on(t):
    return 18.0 <= t <= 102.0 or 128.0 <= t <= 192.0


def current_a(t):
    v = speed_kmh(t) / 3.6
    dv = (speed_kmh(t + 0.05) - speed_kmh(t - 0.05)) / 3.6 / 0.1
    return 3.0 + 1.5 * v + 40.0 * dv  # regen when it slows


frames = []  # (t, id, data bytes)
t = 0.0
while t < 200.0:  # wheel speed at about 30 Hz
    raw = round(speed_kmh(t) / 0.04)
    frames.append((t, IDS["WHEEL_SPEED"], raw.to_bytes(2, "little") * 2 + bytes(4)))
    t += 1 / 30.0 + rnd.uniform(-0.002, 0.002)
t = 0.3
while t < 200.0:  # the BMS at 1 Hz: 0 until it wakes at 15 s
    soc = 0 if t < 15.0 else 113  # 56.5 %
    frames.append((t, IDS["BMS"], bytes([soc]) + (3950).to_bytes(2, "little") + bytes(5)))
    t += 1.0
t = 18.0
while t < 200.0:  # the inverter at about 20 Hz while the HV is on
    if hv_on(t):
        i = current_a(t)
        v = 400.0 - 0.05 * i
        data = round(v / 0.1).to_bytes(2, "little") + round(i / 0.1).to_bytes(2, "little", signed=True)
        frames.append((t, IDS["INV"], data + bytes(4)))
    t += 0.05 + rnd.uniform(-0.003, 0.003)
t = 0.1
rpm_bad = 0
k = 0
while t < 200.0:  # the motor at 10 Hz, every 97th frame garbage past the DBC's range
    rpm = round(speed_kmh(t) / 3.6 / 0.3 * 9.0 * 60.0 / (2 * math.pi))
    if k % 97 == 50:
        rpm = 65000
        rpm_bad += 1
    frames.append((t, IDS["MOTOR"], rpm.to_bytes(2, "little") + bytes([70]) + bytes(5)))
    t += 0.1
    k += 1
frames.sort(key=lambda f: f[0])
# frames whose DLC differs from the DBC's (the real capture has thousands): every 500th
dlc_bad = 0
for n in range(0, len(frames), 500):
    t, i, d = frames[n]
    if i == IDS["WHEEL_SPEED"]:
        frames[n] = (t, i, d[:6])
        dlc_bad += 1

with open(os.path.join(out, "can.log"), "w") as f:
    for t, i, d in frames:
        f.write("(%.6f) can0 %08X#%s\n" % (T0 + t, i, d.hex().upper()))
with open(os.path.join(out, "car.dbc"), "w") as f:
    f.write(DBC)
with open(os.path.join(out, "car.map"), "w") as f:
    f.write(MAP)
with open(os.path.join(out, "bundle.ini"), "w") as f:
    f.write("[bundle]\nvehicle = vw-beetle\ndbc = car.dbc\nsignal_map = car.map\nname = real bus\n")


def trapezoid(pts, max_gap):
    s = 0.0
    for (t0, x0), (t1, x1) in zip(pts, pts[1:]):
        if t1 - t0 <= max_gap:
            s += 0.5 * (x0 + x1) * (t1 - t0)
    return s


# what the frames say, read back as any reader of the bytes would (the mangled ones left out)
ws = [(t, int.from_bytes(d[0:2], "little") * 0.04 / 3.6) for t, i, d in frames
      if i == IDS["WHEEL_SPEED"] and len(d) == 8]
pw = [(t, int.from_bytes(d[0:2], "little") * 0.1 * int.from_bytes(d[2:4], "little", signed=True) * 0.1)
      for t, i, d in frames if i == IDS["INV"]]
expect = {
    "distance_km": trapezoid(ws, 1.0) / 1000.0,
    "energy_kwh": trapezoid(pw, 1.0) / 3.6e6,
    "soc_pct": 56.5,
    "rpm_out_of_range": rpm_bad,
    "dlc_mismatch": dlc_bad,
}
json.dump(expect, open(os.path.join(out, "expect.json"), "w"))

#!/usr/bin/env python3
"""A simulated OBD-II ECU on a SocketCAN interface, for test_obd_uml.sh.

Answers SAE J1979 mode 01 single-PID requests (on 0x7DF or 0x7E0) from 0x7E8 after --delay-ms:
PID 0C engine speed = 800 + 20 t rpm, 0D vehicle speed = (t mod 100) km/h, with t the seconds
since the ECU started (CLOCK_MONOTONIC); other PIDs get 7F 01 12 (not supported). It is silent
(the ignition off) in the windows --silent A:B (seconds since start, repeatable). Every request
it sees is logged as "<monotonic s> <id hex> <pid hex>" to --log, and its start time as
"start <monotonic s>". Independent of evtelem: only the standard's byte layout.
"""
import argparse
import socket
import struct
import sys
import time

FMT = "=IB3x8s"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("iface")
    ap.add_argument("--log", required=True)
    ap.add_argument("--silent", action="append", default=[])
    ap.add_argument("--delay-ms", type=float, default=5.0)
    ap.add_argument("--duration", type=float, default=600.0)
    a = ap.parse_args()
    windows = [tuple(float(x) for x in w.split(":")) for w in a.silent]
    s = socket.socket(socket.PF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
    s.bind((a.iface,))
    s.settimeout(0.5)
    t0 = time.monotonic()
    log = open(a.log, "w", buffering=1)
    log.write("start %.6f\n" % t0)
    while time.monotonic() - t0 < a.duration:
        try:
            frame = s.recv(16)
        except socket.timeout:
            continue
        now = time.monotonic()
        can_id, dlc, data = struct.unpack(FMT, frame)
        if can_id not in (0x7DF, 0x7E0) or dlc < 3 or data[0] != 2 or data[1] != 0x01:
            continue
        pid = data[2]
        log.write("%.6f %X %02X\n" % (now, can_id, pid))
        t = now - t0
        if any(lo <= t < hi for lo, hi in windows):
            continue
        time.sleep(a.delay_ms / 1000.0)
        t = time.monotonic() - t0
        if pid == 0x0C:
            raw = int(round((800.0 + 20.0 * t) * 4))
            payload = bytes([4, 0x41, 0x0C, (raw >> 8) & 0xFF, raw & 0xFF])
        elif pid == 0x0D:
            payload = bytes([3, 0x41, 0x0D, int(t) % 100])
        else:
            payload = bytes([3, 0x7F, 0x01, 0x12])
        s.send(struct.pack(FMT, 0x7E8, 8, payload.ljust(8, b"\x00")))
    return 0


if __name__ == "__main__":
    sys.exit(main())

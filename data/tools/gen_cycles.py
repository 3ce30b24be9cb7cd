#!/usr/bin/env python3
"""Converts the public standard cycles in ../shared/reference/cycles/ into the thesis's route
file format (speed mph, elevation m; 1 Hz) with a header naming each source.
Run from the repository root:  python3 data/tools/gen_cycles.py ../shared/reference/cycles
The outputs in data/cycles/ are committed; this script documents how they were made."""
import csv, os, sys

MPS_PER_MPH = 0.44704
FASTSIM = "NREL/fastsim @ bd9111bb, python/fastsim/resources/cycles/{f} (Apache-2.0, data/cycles/LICENSE-fastsim-Apache-2.0)"
ADVISOR = "NREL ADVISOR 2003 via sateesh12/impact-of-uc-on-li-ion @ d8096cba, advisor/data/drive_cycle/{f} (ADVISOR licence, data/cycles/LICENSE-ADVISOR)"
SFUDS = "Yogesh-Automotive/Range-Estimation @ a0850a59, SFUDS.xls (a published standard trace; no licence stated, used as data)"

CYCLES = [
    ("udds", "udds.csv", "mps", "UDDS: EPA Urban Dynamometer Driving Schedule (FTP-72)", FASTSIM, ""),
    ("ftp75", "ftp75_derived.csv", "mps", "FTP-75: EPA Federal Test Procedure without the 600 s soak", FASTSIM.format(f="udds.csv") + "; derived: UDDS 0..1369 s then UDDS 1..505 s", "nofmt"),
    ("hwfet", "hwfet.csv", "mps", "HWFET: EPA Highway Fuel Economy Test", FASTSIM, ""),
    ("us06", "us06.csv", "mps", "US06: EPA supplemental FTP, aggressive driving", FASTSIM, ""),
    ("nedc", "nedc.csv", "mps", "NEDC: New European Driving Cycle (the thesis's NEDCL)", FASTSIM, ""),
    ("nycc", "CYC_NYCC.csv", "mph", "NYCC: New York City Cycle", ADVISOR, ""),
    ("sfuds", "SFUDS.csv", "mph", "SFUDS: Simplified Federal Urban Driving Schedule (USABC), speed version", SFUDS, ""),
    ("csc", "CYC_CSHVR_Vehicle.csv", "mph", "CSC: City Suburban Cycle, RECONSTRUCTION from the City Suburban Heavy Vehicle Route (CSHVR, 1780 s / 10.81 km; the published CSC is 1700 s / 10.75 km)", ADVISOR, ""),
]

def main(src):
    out_dir = os.path.join(os.path.dirname(__file__), "..", "cycles")
    for name, fname, unit, title, source, flag in CYCLES:
        rows = list(csv.reader(open(os.path.join(src, fname))))
        head, rows = rows[0], rows[1:]
        col = 1
        speeds = []
        for r in rows:
            v = float(r[col])
            speeds.append(v / MPS_PER_MPH if unit == "mps" else v)
        dist_mi = sum(0.5 * (a + b) for a, b in zip(speeds, speeds[1:])) / 3600.0
        src_line = source if flag == "nofmt" else source.format(f=fname)
        with open(os.path.join(out_dir, name + ".csv"), "w") as f:
            f.write(f"# {title}\n")
            f.write(f"# Source: {src_line}\n")
            f.write(f"# {len(speeds)} samples at 1 Hz ({len(speeds) - 1} s), {dist_mi:.3f} mi; flat (elevation 0).\n")
            f.write("# Route file format of the thesis (ch. 5 section 3.2): speed mph, elevation m.\n")
            f.write("speed_mph,elevation_m\n")
            for v in speeds:
                f.write(f"{v:.4f},0\n")
        print(f"{name}: {len(speeds) - 1} s, {dist_mi:.3f} mi")

if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "../shared/reference/cycles")

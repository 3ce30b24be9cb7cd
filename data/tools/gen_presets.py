#!/usr/bin/env python3
"""Builds the motor and pack presets in data/motors/ and data/packs/.

No digitized manufacturer maps of the NetGain WarP 9 or the Azure Dynamics AC55 are public,
nor the voltage curves the thesis digitized with TechDig. These presets are therefore
documented APPROXIMATIONS built from published ratings and the thesis's own figures:
  * torque curve: constant torque to the base speed, constant power above it, and for the
    series DC motor a linear fade to its speed limit (commutation / back-EMF limit);
  * efficiency: eta = P / (P + losses) with losses = copper k_c T^2 + iron k_i w + windage
    k_w w^3 + a constant, the coefficients chosen for the stated peak efficiency;
  * cell voltage: an open-circuit curve over depth of discharge for the chemistry, minus a
    per-C-rate drop.
Edit the generated INI files, or point [motor] map / [battery] pack at your own, when you have
real data. Run from the repository root: python3 data/tools/gen_presets.py
"""
import math, os

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "..")

def fmt(xs, p=4):
    return ", ".join(f"{x:.{p}g}" for x in xs)

def motor(name, title, notes, t_peak, p_peak_w, n_max, fade_from, peak_eff, k_split, speeds, torques):
    w_base = p_peak_w / t_peak
    def tmax(rpm):
        w = rpm * 2 * math.pi / 60
        t = t_peak if w <= w_base else p_peak_w / w
        if fade_from and rpm > fade_from:
            t *= max(0.0, (n_max - rpm) / (n_max - fade_from))
        return t
    # Loss coefficients: at the rated point (half peak torque, 60 % of max speed) losses give
    # peak_eff; split between copper, iron, windage and fixed as k_split.
    t_r, w_r = 0.5 * t_peak, 0.6 * n_max * 2 * math.pi / 60
    p_r = t_r * w_r
    loss_r = p_r * (1 / peak_eff - 1)
    kc = k_split[0] * loss_r / t_r ** 2
    ki = k_split[1] * loss_r / w_r
    kw = k_split[2] * loss_r / w_r ** 3
    p0 = k_split[3] * loss_r
    def eff(t, rpm):
        w = rpm * 2 * math.pi / 60
        p = t * w
        if p <= 0:
            return 0.05
        return p / (p + kc * t * t + ki * w + kw * w ** 3 + p0)
    curve_rpm = [r for r in range(0, n_max + 1, 250)]
    lines = [f"# {title}", "# APPROXIMATION, not manufacturer data: see data/tools/gen_presets.py and docs/model.md."]
    lines += [f"# {n}" for n in notes]
    lines += ["[motor]", f"name = {title}", f"max_speed_rpm = {n_max}", "", "[torque_curve]",
              f"speed_rpm = {fmt(curve_rpm, 6)}",
              f"torque_nm = {fmt([tmax(r) for r in curve_rpm], 5)}", "",
              "[efficiency_map]",
              "# columns: speed_rpm; one efficiency line per torque_nm row, lowest torque first",
              f"speed_rpm = {fmt(speeds, 6)}", f"torque_nm = {fmt(torques, 6)}"]
    for t in torques:
        lines.append("efficiency = " + ", ".join(f"{eff(t, s):.3f}" for s in speeds))
    open(os.path.join(OUT, "motors", name + ".ini"), "w").write("\n".join(lines) + "\n")

def pack(name, title, notes, chem, keys, ocv, drop_v_per_c):
    dod = [0, 0.02, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 0.98, 1.0]
    crates = [0, 0.05, 0.2, 0.5, 1, 2, 3, 5]
    lines = [f"# {title}", "# Cell data from the thesis where it gives them (ch. 3 Tables 1 and 4, ch. 4 Tables 4 and 9);"
             " the voltage map is an APPROXIMATION: see data/tools/gen_presets.py."]
    lines += [f"# {n}" for n in notes]
    lines += ["[battery]", f"name = {title}"]
    lines += [f"{k} = {v}" for k, v in keys]
    lines += ["", "[voltage_map]", "# cell terminal voltage [V]; columns: dod (depth of discharge), one cell_v line per c_rate row",
              f"dod = {fmt(dod)}", f"c_rate = {fmt(crates)}"]
    for c in crates:
        lines.append("cell_v = " + ", ".join(f"{max(ocv(d) - drop_v_per_c(d) * c, 0.5 * ocv(1.0)):.3f}" for d in dod))
    open(os.path.join(OUT, "packs", name + ".ini"), "w").write("\n".join(lines) + "\n")

def interp(xs, ys):
    def f(x):
        for i in range(len(xs) - 1):
            if x <= xs[i + 1]:
                return ys[i] + (ys[i + 1] - ys[i]) * (x - xs[i]) / (xs[i + 1] - xs[i])
        return ys[-1]
    return f

def main():
    os.makedirs(os.path.join(OUT, "motors"), exist_ok=True)
    os.makedirs(os.path.join(OUT, "packs"), exist_ok=True)
    motor("netgain-warp9", "NetGain WarP 9 series-wound DC motor at 120 V (approximation)",
          ["Peak torque 244 N m and power 51 kW: the thesis's motor panel for the Beetle (ch. 5 Figure 7,",
           "'Estimated Torque 244 N.m', 'Estimated Power 51 kW'); constant torque to 2,000 rpm, constant",
           "power to 5,000 rpm, then a linear fade to the 8,000 rpm limit typical of a series DC motor.",
           "Peak efficiency about 90 % (the panel's constant-efficiency default is 90 %)."],
          t_peak=244.0, p_peak_w=51000.0, n_max=8000, fade_from=5000, peak_eff=0.90,
          k_split=(0.60, 0.25, 0.10, 0.05),
          speeds=list(range(0, 8001, 250)), torques=[0, 2, 5, 10, 15] + list(range(20, 251, 10)))
    motor("azure-ac55", "Azure Dynamics AC55 three-phase induction motor (approximation)",
          ["Assumed ratings: 55 kW peak (the model number), 160 N m peak torque to the base speed,",
           "10,000 rpm limit, peak efficiency about 92 % (typical of a traction induction motor)."],
          t_peak=160.0, p_peak_w=55000.0, n_max=10000, fade_from=0, peak_eff=0.92,
          k_split=(0.55, 0.30, 0.10, 0.05),
          speeds=list(range(0, 10001, 250)), torques=[0, 2, 5, 10, 15] + list(range(20, 171, 10)))

    lead = interp([0, 0.2, 0.5, 0.8, 0.95, 1.0], [12.75, 12.55, 12.20, 11.85, 11.60, 11.30])
    lead_drop = lambda d: 0.45 + 0.6 * d ** 3
    lfp = interp([0, 0.02, 0.1, 0.3, 0.7, 0.9, 0.95, 0.98, 1.0], [3.45, 3.38, 3.33, 3.30, 3.27, 3.20, 3.10, 2.90, 2.50])
    lfp_drop = lambda d: 0.04 + 0.08 * d ** 4
    lipo = interp([0, 0.1, 0.2, 0.5, 0.8, 0.9, 0.95, 1.0], [4.15, 4.02, 3.95, 3.78, 3.65, 3.55, 3.45, 3.00])
    lipo_drop = lambda d: 0.05 + 0.10 * d ** 4

    lead_keys = [("series", 10), ("parallel", 1), ("cell_voltage_v", 12), ("cell_capacity_ah", 115),
                 ("cell_resistance_ohm", 0.1), ("peukert_k", 1.2), ("specific_energy_wh_kg", 42.9)]
    lead_notes = ["Discover Energy EV31A-A 12 V 115 Ah blocks, 10S1P (ch. 4 Table 4: 120 V, 115 Ah, 0.1 ohm).",
                  "specific_energy_wh_kg 42.9 makes Eq. 40 give Table 4's 354 kg for 13.8 kWh (no cell mass is published in the thesis).",
                  "peukert_k 1.2: typical of deep-cycle lead-acid (Larminie & Lowry: 1.1-1.3); not from a datasheet.",
                  "The extended (ch. 3) model has no coefficients for lead-acid (ch. 5: 'Not Available for Lead-Acid')."]
    pack("discover-ev31a", "Discover Energy EV31A-A lead-acid pack (10S1P)", lead_notes, "lead-acid", lead_keys, lead, lead_drop)
    pack("generalized-lead-acid", "Generalized lead-acid pack (EV31A-A blocks; set series and parallel)", lead_notes, "lead-acid", lead_keys, lead, lead_drop)

    def li_keys(s, p, v, ah, a, b, g, cr0, mass_g):
        return [("series", s), ("parallel", p), ("cell_voltage_v", v), ("cell_capacity_ah", ah),
                ("cell_resistance_ohm", 0.06), ("peukert_k", a), ("alpha", a), ("beta", b), ("gamma", g),
                ("cr0_pct", cr0), ("specific_energy_wh_kg", round(v * ah / (mass_g / 1000.0), 1))]
    kok = li_keys(38, 2, 3.7, 60, 1.0486, 2.9988, 1.0259, 127.33, 1301)
    kok_notes = ["Kokam SLPB96255255 60 Ah LiPo pouch, 38S2P (ch. 4: 140 V, 120 Ah, 16.8 kWh).",
                 "alpha, beta, gamma, cr0_pct: ch. 3 Table 4; peukert_k = alpha; 0.06 ohm: ch. 4 section 3.4;",
                 "specific energy from the 1301 g cell mass of ch. 3 Table 1."]
    pack("kokam-slpb96255255", "Kokam SLPB96255255 LiPo pack (38S2P)", kok_notes, "lipo", kok, lipo, lipo_drop)
    pack("generalized-lipo", "Generalized LiPo pack (Kokam SLPB96255255 cells; set series and parallel)", kok_notes, "lipo", kok, lipo, lipo_drop)
    calb = li_keys(104, 1, 3.2, 100, 1.0269, 0.3072, 1.0032, 119.80, 3256)
    calb_notes = ["CALB 100 Ah LiFePO4 prismatic, 104S1P (ch. 4 Table 9: 333 V, 34 kWh).",
                  "alpha, beta, gamma, cr0_pct: ch. 3 Table 4; specific energy from the 3256 g cell of ch. 3 Table 1",
                  "(Eq. 40 then gives 372 kg; Table 9 states 343 kg, which the gmc-jimmy preset sets as battery_mass_kg)."]
    pack("calb-100", "CALB 100 Ah LiFePO4 pack (104S1P)", calb_notes, "lifepo4", calb, lfp, lfp_drop)
    pack("generalized-lifepo4", "Generalized LiFePO4 pack (CALB 100 Ah cells; set series and parallel)", calb_notes, "lifepo4", calb, lfp, lfp_drop)
    ts = li_keys(44, 1, 3.2, 90, 1.0213, 0.4393, 1.0047, 121.95, 3018)
    pack("thundersky-lfp90", "ThunderSky LFP90 LiFePO4 pack (44S1P)",
         ["ThunderSky LFP90 90 Ah; ch. 3 Table 4 coefficients, 3018 g (Table 1). 44S1P as the thesis's theoretical Beetle lithium pack."],
         "lifepo4", ts, lfp, lfp_drop)
    hw = li_keys(44, 1, 3.2, 100, 1.0287, 1.7809, 1.0193, 126.04, 3700)
    pack("headway-38140s", "Headway 38140S LiFePO4 pack (1S10P 100 Ah modules, 44S1P)",
         ["Headway 38140S cells as tested in ch. 3: 10 in parallel form one 100 Ah, 3700 g module (Table 1);",
          "the Table 4 coefficients are for that module, so a 'cell' here is the module. 44S1P as above."],
         "lifepo4", hw, lfp, lfp_drop)

if __name__ == "__main__":
    main()

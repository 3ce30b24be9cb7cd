/* vehicle: every parameter of the thesis's model in one plain struct (no pointers, no heap),
 * filled once by a loader (formats/profile.c) and read-only to the model afterwards.
 * Field comments give the unit and the thesis source. */
#ifndef EVTELEM_VEHICLE_H
#define EVTELEM_VEHICLE_H

#include "interp.h"

#define EV_MAX_GEARS 8
#define EV_NAME_MAX 96

enum ev_aero_model { EV_AERO_TRADITIONAL, EV_AERO_ADVANCED };
enum ev_rolling_model { EV_ROLLING_TRADITIONAL, EV_ROLLING_ADVANCED };
enum ev_battery_model { EV_BATTERY_PEUKERT, EV_BATTERY_ADVANCED };
enum ev_payload_profile { EV_PAYLOAD_CONSTANT, EV_PAYLOAD_DECREASING };

struct ev_body {
    double mass_unloaded_kg;  /* without battery, passengers, payload (ch. 5 section 3.1) */
    double battery_mass_kg;   /* pack mass incl. packaging (Eq. 40 unless given) */
    double passengers;        /* count, 75 kg each */
    double payload_kg;        /* cargo at the start of each cycle (Eq. 32-34) */
    double gvwr_kg;           /* gross vehicle weight rating, 0 = unknown */
    double frontal_area_m2;   /* A_f (Eq. 35 from height and width unless given) */
    double cd;                /* traditional drag coefficient (Eq. 4) */
    double crr;               /* traditional rolling coefficient mu_RR (Eq. 6) */
    double tire_radius_m;     /* rolling radius r_tire */
    double tire_pressure_kpa; /* p_tire for Grover's model (ch. 2 Eq. 17) */
};

struct ev_aero {
    double a_d;     /* [-] ch. 2 Eq. 7 */
    double b_d_mps; /* [m/s] */
    double k_d;     /* [-] yaw drag, 0 = off */
    int lift;       /* 1 = lift feeds the normal load (ch. 2 Eqs. 9-15), default off */
    double a_l;     /* [1/(m/s)] */
    double b_l;     /* [-] */
    double c_l_mps; /* [m/s] */
    double k_l;     /* [-] */
};

struct ev_rolling {
    double a_rr;  /* [N] ch. 2 Eq. 17 */
    double b_rr;  /* [N/(m/s)] */
    double d_rr;  /* [N/(m/s)^2] */
    double alpha; /* tire pressure exponent [-] */
    double beta;  /* load exponent [-] */
};

struct ev_drivetrain {
    int n_gears;                           /* 1 for a reduction box */
    double gear_ratio[EV_MAX_GEARS];       /* transmission ratios, first gear first */
    double shift_rpm[EV_MAX_GEARS];        /* upshift motor speed out of gear i (ch. 4 3.5) */
    double final_drive;                    /* rear differential ratio G_final */
    double downshift_hysteresis_rpm;       /* 500 in the thesis */
    double efficiency;                     /* transmission efficiency [fraction] as given
                                              ([drivetrain] efficiency); 0 = Eq. 11's
                                              0.99^(2 + N_gears) */
};

struct ev_motor {
    char name[EV_NAME_MAX];
    int use_map;                 /* 1 = efficiency from map and torque curve limits */
    double efficiency;           /* constant efficiency [fraction] when use_map == 0 */
    double max_speed_rpm;        /* operational speed limit, 0 = none */
    struct ev_table1 torque_max; /* x: speed [rpm], y: peak shaft torque [N m] */
    struct ev_table2 eff_map;    /* x: speed [rpm], y: shaft torque [N m], z: efficiency */
    double current_limit_a;      /* battery current limit incl. accessories (ch. 5 3.3) */
    double regen_ratio;          /* theta_regen [fraction] (Eq. 19), 0 = no regen */
    double regen_current_limit_a;/* largest charging current [A] */
    double regen_soc_max;        /* regen only below this SOC [fraction], 0.95 */
    int regen_through_drivetrain;/* 1: the regen power passes the transmission and the motor
                                    (ratio x P_wheel x eta_t x eta_motor) instead of Eq. 19's
                                    ratio of the wheel power at the battery */
};

struct ev_pack {
    char name[EV_NAME_MAX];
    int series;                  /* cells in series per string (xS) */
    int parallel;                /* strings in parallel (yP) */
    double cell_voltage_v;       /* nominal cell voltage */
    double cell_capacity_ah;     /* 20-h capacity of one cell (= one string) */
    double cell_resistance_ohm;  /* R_batt of Eqs. 17-18 (the thesis's "cell impedance") */
    double peukert_k;            /* Peukert constant k (Eq. 20) */
    double alpha, beta, gamma;   /* ch. 3 Eq. 10 coefficients [-], gamma in Ah per A-h unit */
    double cr0_pct;              /* C_r^0 as % of cell capacity (ch. 3 Table 4) */
    double capacity_factor;      /* usable share of the rated capacity (aged or cold pack):
                                    scales the capacity the SOC counts against, 1 = as rated */
    double specific_energy_wh_kg;/* for Eq. 39-40 pack mass, 0 = unknown */
    struct ev_table2 vmap;       /* x: depth of discharge [fraction], y: C-rate [1/h],
                                    z: cell terminal voltage [V]; empty = nominal voltage */
    double initial_soc_pct;      /* 99 by default (ch. 4 section 3.4) */
    double temperature_c;        /* average battery temperature */
};

struct ev_environment {
    double air_density_kg_m3;
    double wind_mps;             /* steady wind speed, 0 = calm */
    double wind_angle_deg;       /* from the direction of travel: 0 tailwind, 180 headwind */
};

/* The coastdown polynomial F = a + b V + c V^2 that manufacturers and the EPA publish. When
 * enabled it replaces the aero and rolling models: a (times the mass over mass_ref_kg,
 * times cos theta) and b V are the rolling part, c v_x |v_x| (relative air speed, times the
 * air density over rho_ref) the aerodynamic part. */
struct ev_roadload {
    int enabled;
    double a_n;           /* [N] */
    double b_n_per_mps;   /* [N/(m/s)] */
    double c_n_per_mps2;  /* [N/(m/s)^2] at rho_ref */
    double rho_ref_kg_m3; /* air density the coefficients hold for (the profile's density) */
    double mass_ref_kg;   /* mass a holds for ([roadload] mass_kg, else the declared mass) */
};

struct ev_charger {
    double voltage_v;            /* supply voltage (Eq. 24) */
    double current_a;            /* supply current */
    double efficiency;           /* charger and line efficiency [fraction] */
};

struct ev_options {
    double top_speed_limit_mps;  /* route speeds above this are clipped (ch. 4 3.6); 0 = off */
    int distance_recovery;       /* ch. 4 3.7 */
    int idle_off;                /* accessories off after 60 s stopped (ch. 4 3.9) */
    double idle_off_s;           /* 60 */
    enum ev_payload_profile payload_profile;
    double soc_floor_pct;        /* cycle-count runs stop here (10 %) */
};

struct ev_vehicle {
    char name[EV_NAME_MAX];
    enum ev_aero_model aero_model;
    enum ev_rolling_model rolling_model;
    enum ev_battery_model battery_model;
    struct ev_body body;
    struct ev_aero aero;
    struct ev_rolling rolling;
    struct ev_drivetrain drivetrain;
    struct ev_motor motor;
    struct ev_pack pack;
    double accessory_w;          /* average accessory draw P_acc (Eq. 43) */
    struct ev_environment env;
    struct ev_charger charger;
    struct ev_options opt;
    struct ev_roadload roadload;
    double accessory_extra_w;    /* the part of accessory_w that a drive's measured accessory
                                    channel does not see ([accessories] extra_w: the drive
                                    unit's no-load losses, say) */
    struct {                     /* how well a calibration ([calibration], written by evtelem
                                    residual --apply) predicted the drives it held out: the
                                    model never reads it, the loop's intervals do */
        double energy_interval_pct; /* |energy error| within this [%] ... */
        double interval_level;      /* ... at this level (0 = no calibration recorded) */
        int drives;                 /* over this many held-out drives */
    } calib;
};

/* Sets v to the model's neutral defaults (no vehicle: zero masses, thesis options on their
 * defaults: 500 rpm downshift hysteresis, regen below 95 % SOC, 60 s idle-off, 10 % floor,
 * standard air, 99 % initial SOC, 25 degC). */
void ev_vehicle_defaults(struct ev_vehicle *v);

/* Total mass m = m_base + m_pack + m_passengers + m_payload (Eq. 32) at the start of a cycle. */
double ev_vehicle_mass_kg(const struct ev_vehicle *v);

/* Payload that fills the vehicle to frac of its GVWR margin (Eq. 34), never negative. */
double ev_payload_from_gvwr_kg(const struct ev_vehicle *v, double frac);

#endif

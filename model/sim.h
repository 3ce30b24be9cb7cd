/* sim: the time-step model (ch. 4 Eqs. 1-22 with the current, torque and speed limits) and
 * the route simulation around it (termination, range, energy, charge time).
 *
 * ev_step() is the model step that shadow mode and the residual loop reuse: it reads no
 * clock, does no I/O and does not allocate. The route simulation calls it once per sample;
 * a callback sees every step (for time series) without the model knowing about files. */
#ifndef EVTELEM_SIM_H
#define EVTELEM_SIM_H

#include <stddef.h>

#include "vehicle.h"

/* Constants derived once from a vehicle (ev_derive). */
struct ev_derived {
    double eta_transmission; /* Eq. 11 */
    double c_total_ah;       /* capacity one string's SOC counts against (Eq. 22-23) */
    double mass_kg;          /* Eq. 32 at the start of a cycle, payload included */
    double v_max_mps;        /* motor speed limit in the top gear, INFINITY if none */
    double speed_cap_mps;    /* min(top speed limit, v_max): route speeds are clipped to it */
};

/* State carried from step to step. */
struct ev_state {
    double t_s;             /* simulated time */
    double v_mps;           /* speed at the end of the last step */
    int gear;               /* 0-based */
    double cr_ah;           /* charge removed from one string (Eq. 20/21) */
    double soc;             /* state of charge [fraction] (Eq. 22) */
    double i_a;             /* pack current of the last step, + = discharge */
    double dist_m;          /* distance travelled (Eq. 41) */
    double energy_kwh;      /* battery terminal energy out, net of regen (integral of Eq. 15) */
    double accessory_kwh;   /* accessory energy */
    double regen_kwh;       /* energy returned to the battery terminals */
    double stopped_s;       /* time continuously stopped, for idle-off */
    double ah_out;          /* plain coulomb count of the pack current [Ah] */
};

/* One step's inputs. */
struct ev_step_in {
    double dt_s;             /* step length */
    double v_target_mps;     /* requested speed at the end of the step */
    double theta_rad;        /* road angle over the step (Eq. 3) */
    double mass_kg;          /* total mass this step (Eqs. 32-33) */
    double accessory_w;      /* accessory draw before idle-off (Eq. 43) */
    double wind_mps;         /* see ev_airflow(): angle 0 = tailwind */
    double wind_angle_rad;
    double air_density_kg_m3;
    int apply_limits;        /* 1: current, torque and power limits reduce the speed (the
                                simulation); 0: follow v_target at any cost (shadow mode) */
    /* Effects the declared vehicle lacks (the residual loop adds them; 0 = none). */
    double extra_force_n;    /* constant resistive force while moving (dragging brake) */
    double extra_cda_m2;     /* added drag area C_D A_f */
    double drivetrain_delta; /* motor x transmission efficiency scaled by (1 + delta) */
    double regen_delta;      /* added to the declared regen ratio (result kept in 0..1) */
};

/* Flags in ev_step_out.limited. */
enum {
    EV_LIMIT_CURRENT = 1,  /* battery current limit */
    EV_LIMIT_TORQUE = 2,   /* motor torque curve */
    EV_LIMIT_POWER = 4,    /* beyond the pack's maximum power (Eq. 18 has no real root) */
    EV_LIMIT_REGEN = 8,    /* regen current clipped, rest to the friction brakes */
};

/* Everything a step computed: the chapter 5 plot list's variables. */
struct ev_step_out {
    double v_target_mps, v_mps, v_mean_mps;
    double theta_rad;
    int gear;
    double f_grade_n, f_aero_n, f_rolling_n, f_accel_n, f_total_n; /* Eq. 1 */
    double p_wheel_w;        /* Eq. 9 */
    double motor_speed_rpm, motor_torque_nm, motor_efficiency;
    double p_motor_out_w;    /* Eq. 10 (corrected) */
    double p_motor_in_w;     /* Eq. 14, or Eq. 19 when braking */
    double p_accessory_w;
    double p_batt_w;         /* Eq. 15, battery terminal power */
    double v_batt_v;         /* pack voltage from the map */
    double i_batt_a;         /* Eq. 18 */
    double soc;              /* after the step */
    double loss_transmission_w, loss_motor_w, loss_battery_w, p_friction_brake_w;
    int limited;             /* EV_LIMIT_* of the requested speed */
};

/* Fills d from v. Returns 0, or -1 if v cannot be simulated (non-positive mass, capacity,
 * voltage or tire radius); the loader validates first, so -1 means a caller bug. */
int ev_derive(const struct ev_vehicle *v, struct ev_derived *d);

/* Starts a state at the vehicle's initial SOC, at rest in first gear. */
void ev_state_init(const struct ev_vehicle *v, const struct ev_derived *d, struct ev_state *s);

/* Advances s by one step. out may be NULL. Returns the EV_LIMIT_* flags of the requested
 * speed (0 = it was reached). */
int ev_step(const struct ev_vehicle *v, const struct ev_derived *d, struct ev_state *s,
            const struct ev_step_in *in, struct ev_step_out *out);

/* A route: speed and elevation samples at a fixed step. The caller owns the arrays. */
struct ev_route {
    const double *speed_mps;
    const double *elevation_m; /* NULL = flat */
    size_t n;                  /* samples, >= 2 */
    double dt_s;               /* 1 for the thesis's route files */
};

enum ev_stop_rule {
    EV_STOP_CYCLES,    /* run `cycles` times, stopping early at the SOC floor (10 %) */
    EV_STOP_SOC,       /* repeat until the SOC limit */
};

struct ev_sim_opts {
    enum ev_stop_rule rule;
    int cycles;            /* for EV_STOP_CYCLES, >= 1 */
    double soc_limit_pct;  /* for EV_STOP_SOC */
    int max_cycles;        /* safety bound for EV_STOP_SOC, e.g. 10000 */
};

enum ev_stop_reason {
    EV_STOPPED_CYCLES_DONE,
    EV_STOPPED_SOC_FLOOR,   /* cycle-count run hit the 10 % floor */
    EV_STOPPED_SOC_LIMIT,
    EV_STOPPED_NO_DISCHARGE,/* a whole cycle did not lower the SOC: range is unbounded */
    EV_STOPPED_MAX_CYCLES,
};

struct ev_sim_result {
    double range_mi;          /* distance driven */
    double cycles_complete;   /* whole cycles plus the fraction of the last */
    double ending_soc_pct;
    double energy_kwh;        /* battery terminal energy, regen subtracted */
    double accessory_kwh;
    double regen_kwh;
    double charge_time_h;     /* Eq. 26 */
    double wh_per_mi;
    double duration_s;
    double final_voltage_v;
    double mean_current_a;    /* over the driven time */
    double route_distance_mi; /* distance the route asked for (after the top speed limit) */
    long steps, limited_steps;
    enum ev_stop_reason reason;
};

typedef void (*ev_step_fn)(void *ctx, int cycle, const struct ev_state *s,
                           const struct ev_step_out *out);

/* Simulates the route with the given termination rule. on_step (may be NULL) is called after
 * every step. Returns 0, or -1 for invalid arguments (route shorter than 2 samples, dt <= 0,
 * bad options, or a vehicle ev_derive rejects). */
int ev_sim_route(const struct ev_vehicle *v, const struct ev_route *r,
                 const struct ev_sim_opts *o, ev_step_fn on_step, void *ctx,
                 struct ev_sim_result *res);

#endif

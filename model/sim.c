/* sim: the ch. 4 time-step model and the route simulation. */
#include <math.h>
#include <string.h>

#include "battery.h"
#include "forces.h"
#include "powertrain.h"
#include "roadload.h"
#include "sim.h"
#include "units.h"

#define SPEED_STEP_MPS 0.1    /* the current-limit loop's velocity decrement (ch. 4) */
#define RECOVERY_GAP_M 10.0   /* distance recovery engages beyond this deficit (ch. 4 3.7) */
#define RECOVERY_BOOST_MPS2 10.0 /* "physically unachievable" target: +1 g per second */

int ev_derive(const struct ev_vehicle *v, struct ev_derived *d)
{
    const struct ev_drivetrain *dt = &v->drivetrain;

    memset(d, 0, sizeof(*d));
    d->eta_transmission = ev_drivetrain_efficiency(dt);
    d->c_total_ah = ev_pack_soc_capacity_ah(&v->pack, v->battery_model);
    d->mass_kg = ev_vehicle_mass_kg(v);
    if (!(d->mass_kg > 0.0) || !(d->c_total_ah > 0.0) || !(v->body.tire_radius_m > 0.0) ||
        !(ev_pack_voltage_v(&v->pack) > 0.0) || dt->n_gears < 1 || dt->n_gears > EV_MAX_GEARS ||
        v->pack.parallel < 1)
        return -1;
    d->v_max_mps = HUGE_VAL;
    if (v->motor.use_map && v->motor.max_speed_rpm > 0.0)
        d->v_max_mps = v->motor.max_speed_rpm * EV_RPM_TO_RADPS * v->body.tire_radius_m /
                       ev_overall_ratio(dt, dt->n_gears - 1);
    d->speed_cap_mps = d->v_max_mps;
    if (v->opt.top_speed_limit_mps > 0.0 && v->opt.top_speed_limit_mps < d->speed_cap_mps)
        d->speed_cap_mps = v->opt.top_speed_limit_mps;
    return 0;
}

void ev_state_init(const struct ev_vehicle *v, const struct ev_derived *d, struct ev_state *s)
{
    memset(s, 0, sizeof(*s));
    s->soc = v->pack.initial_soc_pct / 100.0;
    s->cr_ah = (1.0 - s->soc) * d->c_total_ah;
}

static double aero_force_n(const struct ev_vehicle *v, const struct ev_step_in *in,
                           struct ev_airflow air)
{
    if (v->roadload.enabled)
        return ev_roadload_aero_n(&v->roadload, in->air_density_kg_m3, air);
    if (v->aero_model == EV_AERO_ADVANCED)
        return ev_force_drag_advanced_n(in->air_density_kg_m3, v->body.frontal_area_m2,
                                        v->aero.a_d, v->aero.b_d_mps, v->aero.k_d, air);
    return ev_force_drag_traditional_n(in->air_density_kg_m3, v->body.frontal_area_m2,
                                       v->body.cd, air);
}

static double rolling_force_n(const struct ev_vehicle *v, const struct ev_derived *d,
                              const struct ev_step_in *in, double normal_n, double v_mps)
{
    double f;

    if (v_mps <= 0.0)
        return 0.0; /* at rest no wheel turns: no rolling loss, and P = F V is 0 anyway */
    if (v->roadload.enabled) /* a is the rolling force at the declared mass */
        return ev_roadload_rolling_n(&v->roadload, v_mps,
                                     in->mass_kg / (v->roadload.mass_ref_kg > 0.0
                                                        ? v->roadload.mass_ref_kg : d->mass_kg),
                                     in->theta_rad);
    if (v->rolling_model == EV_ROLLING_ADVANCED)
        f = ev_force_rolling_grover_n(v->body.tire_pressure_kpa, normal_n, v->rolling.a_rr,
                                      v->rolling.b_rr, v->rolling.d_rr, v->rolling.alpha,
                                      v->rolling.beta, v_mps);
    else
        f = ev_force_rolling_traditional_n(v->body.crr, normal_n);
    return f;
}

/* Evaluates the step for an end speed v1 without touching the state. Returns EV_LIMIT_*. */
static int eval_step(const struct ev_vehicle *v, const struct ev_derived *d,
                     const struct ev_state *s, const struct ev_step_in *in, double v1,
                     struct ev_step_out *o)
{
    const struct ev_motor *m = &v->motor;
    const struct ev_pack *p = &v->pack;
    double v0 = s->v_mps, vm = 0.5 * (v0 + v1);
    double lift = 0.0, normal, g_ratio, omega, r_ohm, p_batt, i_a;
    struct ev_airflow air = ev_airflow(vm, in->wind_mps, in->wind_angle_rad);
    int lim = 0, acc_on;

    memset(o, 0, sizeof(*o));
    o->v_target_mps = in->v_target_mps;
    o->v_mps = v1;
    o->v_mean_mps = vm;
    o->theta_rad = in->theta_rad;
    o->gear = ev_gear_select(&v->drivetrain, s->gear, v0, v1, v->body.tire_radius_m);

    /* Forces (Eq. 1), evaluated at the step's mean speed; the acceleration term is the
     * backward difference of Eq. 8. With P = F V_mean (Eq. 9 at the midpoint) the
     * acceleration work is exactly the change in kinetic energy. */
    if (v->aero.lift)
        lift = ev_force_lift_n(in->air_density_kg_m3, v->body.frontal_area_m2, v->aero.a_l,
                               v->aero.b_l, v->aero.c_l_mps, v->aero.k_l, air);
    normal = ev_normal_load_n(in->mass_kg, in->theta_rad, lift);
    o->f_grade_n = vm > 0.0 ? ev_force_grade_n(in->mass_kg, in->theta_rad) : 0.0;
    o->f_aero_n = aero_force_n(v, in, air) +
                  0.5 * in->air_density_kg_m3 * in->extra_cda_m2 * air.v_x_mps * fabs(air.v_x_mps);
    o->f_rolling_n = rolling_force_n(v, d, in, normal, vm) + (vm > 0.0 ? in->extra_force_n : 0.0);
    o->f_accel_n = ev_force_accel_n(in->mass_kg, v0, v1, in->dt_s);
    o->f_total_n = o->f_grade_n + o->f_aero_n + o->f_rolling_n + o->f_accel_n;
    o->p_wheel_w = o->f_total_n * vm;

    g_ratio = ev_overall_ratio(&v->drivetrain, o->gear);
    omega = ev_motor_speed_radps(g_ratio, vm, v->body.tire_radius_m);
    o->motor_speed_rpm = omega * EV_RADPS_TO_RPM;
    o->p_motor_out_w = ev_motor_out_w(o->p_wheel_w, d->eta_transmission);
    /* Torque from force rather than P / omega, so that it is defined when starting. */
    o->motor_torque_nm = o->p_wheel_w >= 0.0
                             ? o->f_total_n * v->body.tire_radius_m / (g_ratio * d->eta_transmission)
                             : o->f_total_n * v->body.tire_radius_m * d->eta_transmission / g_ratio;
    o->motor_efficiency = ev_motor_efficiency(m, o->motor_torque_nm, o->motor_speed_rpm);
    if (in->drivetrain_delta != 0.0) {
        /* the whole motor x transmission chain scaled: fold the factor into the motor
         * (regen is Eq. 19's ratio of the wheel power and does not pass through it, except
         * with [motor] regen_through_drivetrain, where the scaled motor loses on regen too) */
        double eta = o->motor_efficiency * (1.0 + in->drivetrain_delta);
        o->motor_efficiency = eta < 0.05 ? 0.05 : eta > 1.0 ? 1.0 : eta;
    }
    if (o->p_wheel_w >= 0.0) {
        o->p_motor_in_w = o->p_motor_out_w / o->motor_efficiency;
        if (in->apply_limits &&
            o->motor_torque_nm > ev_motor_torque_limit_nm(m, o->motor_speed_rpm) + 1e-9)
            lim |= EV_LIMIT_TORQUE;
        o->loss_transmission_w = o->p_motor_out_w - o->p_wheel_w;
        o->loss_motor_w = o->p_motor_in_w - o->p_motor_out_w;
    } else {
        double ratio = m->regen_ratio + in->regen_delta, p_back;
        ratio = ratio < 0.0 ? 0.0 : ratio > 1.0 ? 1.0 : ratio;
        p_back = ev_regen_power_w(ratio, o->p_wheel_w, s->soc, m->regen_soc_max);
        if (m->regen_through_drivetrain) {
            /* the option: the braking share flows back through the gears and the motor as a
             * generator and loses to each (Eq. 19 takes the ratio at the battery) */
            double at_motor = p_back * d->eta_transmission;
            o->p_motor_in_w = at_motor * o->motor_efficiency;
            o->loss_transmission_w = at_motor - p_back;
            o->loss_motor_w = o->p_motor_in_w - at_motor;
        } else {
            o->p_motor_in_w = p_back;
        }
        o->p_friction_brake_w = -o->p_wheel_w + p_back;
    }

    acc_on = !(v->opt.idle_off && s->stopped_s >= v->opt.idle_off_s && v1 <= 0.0);
    o->p_accessory_w = acc_on ? in->accessory_w : 0.0;

    /* Battery (Eqs. 15, 17, 18). */
    p_batt = o->p_motor_in_w + o->p_accessory_w;
    o->v_batt_v = ev_pack_map_voltage_v(p, s->soc, s->i_a);
    r_ohm = ev_pack_resistance_ohm(p, p_batt);
    if (ev_battery_current_a(o->v_batt_v, r_ohm, p_batt, &i_a) != 0 && in->apply_limits)
        lim |= EV_LIMIT_POWER;
    if (i_a < 0.0 && m->regen_current_limit_a > 0.0 && -i_a > m->regen_current_limit_a) {
        double p_kept;
        i_a = -m->regen_current_limit_a;
        p_kept = o->v_batt_v * i_a - 2.0 * r_ohm * i_a * i_a;
        o->p_friction_brake_w += p_kept - p_batt;
        o->p_motor_in_w += p_kept - p_batt;
        p_batt = p_kept;
        lim |= EV_LIMIT_REGEN;
    }
    if (in->apply_limits && m->current_limit_a > 0.0 && i_a > m->current_limit_a + 1e-9)
        lim |= EV_LIMIT_CURRENT;
    o->p_batt_w = p_batt;
    o->i_batt_a = i_a;
    o->loss_battery_w = 2.0 * r_ohm * i_a * i_a;
    o->limited = lim;
    return lim;
}

#define BLOCKING (EV_LIMIT_CURRENT | EV_LIMIT_TORQUE | EV_LIMIT_POWER)

int ev_step(const struct ev_vehicle *v, const struct ev_derived *d, struct ev_state *s,
            const struct ev_step_in *in, struct ev_step_out *out)
{
    struct ev_step_out o, probe;
    double vt = in->v_target_mps > 0.0 ? in->v_target_mps : 0.0;
    int lim = eval_step(v, d, s, in, vt, &o);

    if (lim & BLOCKING) {
        /* The current-limit loop of ch. 4: lower the speed in 0.1 m/s decrements until the
         * limits hold. Feasibility falls monotonically with speed, so bisect over the
         * decrement count instead of walking it (same answer, ~10 evaluations). */
        long k_hi = (long)floor(vt / SPEED_STEP_MPS + 1e-9), k_lo = 0;
        double v_floor = vt - SPEED_STEP_MPS * (double)k_hi;
        if (v_floor < 0.0)
            v_floor = 0.0;
        if (eval_step(v, d, s, in, v_floor, &probe) & BLOCKING) {
            o = probe; /* cannot hold the limits at any forward speed: stall */
        } else {
            o = probe;
            while (k_hi - k_lo > 1) {
                long mid = (k_hi + k_lo) / 2;
                double vmid = vt - SPEED_STEP_MPS * (double)mid;
                if (eval_step(v, d, s, in, vmid, &probe) & BLOCKING) {
                    k_lo = mid;
                } else {
                    k_hi = mid;
                    o = probe;
                }
            }
        }
        o.v_target_mps = in->v_target_mps;
        o.limited |= lim;
    }

    /* Commit. */
    s->cr_ah += ev_pack_dcr_ah(&v->pack, v->battery_model, o.i_batt_a, in->dt_s);
    s->soc = ev_soc(s->cr_ah, d->c_total_ah);
    o.soc = s->soc;
    s->energy_kwh += o.p_batt_w * in->dt_s / 3.6e6;
    s->accessory_kwh += o.p_accessory_w * in->dt_s / 3.6e6;
    if (o.p_batt_w < 0.0)
        s->regen_kwh -= o.p_batt_w * in->dt_s / 3.6e6;
    s->ah_out += o.i_batt_a * in->dt_s / 3600.0;
    s->dist_m += o.v_mean_mps * in->dt_s;
    s->stopped_s = o.v_mps <= 0.0 ? s->stopped_s + in->dt_s : 0.0;
    s->v_mps = o.v_mps;
    s->gear = o.gear;
    s->i_a = o.i_batt_a;
    s->t_s += in->dt_s;
    if (out)
        *out = o;
    return lim;
}

int ev_sim_route(const struct ev_vehicle *v, const struct ev_route *r,
                 const struct ev_sim_opts *o, ev_step_fn on_step, void *ctx,
                 struct ev_sim_result *res)
{
    struct ev_derived d;
    struct ev_state s;
    struct ev_step_in in;
    struct ev_step_out out;
    double cycle_s, route_m = 0.0, wind_rad, amp_s = 0.0;
    int cycle, max_cycles, done = 0;
    long steps_in_last = 0;

    memset(res, 0, sizeof(*res));
    if (!r || r->n < 2 || !(r->dt_s > 0.0) || !r->speed_mps || !o)
        return -1;
    if (o->rule == EV_STOP_CYCLES && o->cycles < 1)
        return -1;
    if (ev_derive(v, &d) != 0)
        return -1;
    ev_state_init(v, &d, &s);
    max_cycles = o->rule == EV_STOP_CYCLES ? o->cycles : (o->max_cycles > 0 ? o->max_cycles : 10000);
    cycle_s = (double)(r->n - 1) * r->dt_s;
    wind_rad = v->env.wind_angle_deg * EV_PI / 180.0;
    res->reason = EV_STOPPED_CYCLES_DONE;

    memset(&in, 0, sizeof(in));
    in.dt_s = r->dt_s;
    in.wind_mps = v->env.wind_mps;
    in.wind_angle_rad = wind_rad;
    in.air_density_kg_m3 = v->env.air_density_kg_m3;
    in.accessory_w = v->accessory_w;
    in.apply_limits = 1;

    for (cycle = 0; cycle < max_cycles && !done; cycle++) {
        double soc_start = s.soc;
        steps_in_last = 0;
        for (size_t i = 1; i < r->n; i++) {
            double vr0 = r->speed_mps[i - 1], vr1 = r->speed_mps[i];
            double e0 = r->elevation_m ? r->elevation_m[i - 1] : 0.0;
            double e1 = r->elevation_m ? r->elevation_m[i] : 0.0;
            double t_in_cycle = (double)i * r->dt_s;
            double vt = vr1;

            /* the route as the top speed limit leaves it (section 3.6 edits the input) */
            route_m += 0.5 * (fmin(vr0, d.speed_cap_mps) + fmin(vr1, d.speed_cap_mps)) * r->dt_s;
            if (v->opt.distance_recovery && route_m - s.dist_m > RECOVERY_GAP_M)
                vt = s.v_mps + RECOVERY_BOOST_MPS2 * r->dt_s;
            if (vt > d.speed_cap_mps)
                vt = d.speed_cap_mps;
            in.v_target_mps = vt;
            in.theta_rad = ev_road_angle_rad(e0, e1, vr0, vr1, r->dt_s);
            in.mass_kg = d.mass_kg;
            if (v->opt.payload_profile == EV_PAYLOAD_DECREASING)
                in.mass_kg -= v->body.payload_kg * t_in_cycle / cycle_s; /* Eq. 33 */
            if (ev_step(v, &d, &s, &in, &out) & (EV_LIMIT_CURRENT | EV_LIMIT_TORQUE | EV_LIMIT_POWER))
                res->limited_steps++;
            res->steps++;
            steps_in_last++;
            amp_s += out.i_batt_a * r->dt_s;
            if (on_step)
                on_step(ctx, cycle, &s, &out);
            if (o->rule == EV_STOP_CYCLES && s.soc * 100.0 <= v->opt.soc_floor_pct) {
                res->reason = EV_STOPPED_SOC_FLOOR;
                done = 1;
                break;
            }
            if (o->rule == EV_STOP_SOC && s.soc * 100.0 <= o->soc_limit_pct) {
                res->reason = EV_STOPPED_SOC_LIMIT;
                done = 1;
                break;
            }
        }
        if (!done && o->rule == EV_STOP_SOC && !(s.soc < soc_start - 1e-12)) {
            res->reason = EV_STOPPED_NO_DISCHARGE;
            cycle++;
            break;
        }
    }
    if (!done && o->rule == EV_STOP_SOC && res->reason == EV_STOPPED_CYCLES_DONE)
        res->reason = EV_STOPPED_MAX_CYCLES;

    if (done)
        res->cycles_complete = (double)(cycle - 1) + (double)steps_in_last / (double)(r->n - 1);
    else
        res->cycles_complete = (double)cycle;
    res->range_mi = s.dist_m / EV_MI_TO_M;
    res->route_distance_mi = route_m / EV_MI_TO_M;
    res->ending_soc_pct = s.soc * 100.0;
    res->energy_kwh = s.energy_kwh;
    res->accessory_kwh = s.accessory_kwh;
    res->regen_kwh = s.regen_kwh;
    res->duration_s = s.t_s;
    res->final_voltage_v = ev_pack_map_voltage_v(&v->pack, s.soc, s.i_a);
    res->mean_current_a = s.t_s > 0.0 ? amp_s / s.t_s : 0.0;
    res->wh_per_mi = res->range_mi > 0.0 ? s.energy_kwh * 1000.0 / res->range_mi : (double)NAN;
    res->charge_time_h = ev_charge_time_total_h(ev_charge_time_bulk_h(
        s.energy_kwh, ev_charger_power_kw(v->charger.voltage_v, v->charger.current_a,
                                           v->charger.efficiency)));
    return 0;
}

/* test_sim: the time-step model and the route simulation: cycles, energy conservation computed
 * by hand, limits, regen, idle-off, termination, performance and property tests. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include "check.h"
#include "plain_car.h"

#include "perf.h"
#include "profile.h"
#include "route.h"
#include "sim.h"
#include "units.h"

/* A complete profile without a preset: traditional models, constant 90 % motor, no
 * resistance, no accessories, no voltage map. */
static const char *plain_profile = PLAIN_CAR_MOTOR
                                   PLAIN_CAR_BATTERY
                                   "initial_soc_pct = 100\n";

static void load(struct ev_vehicle *v, const char *text, const char *const *sets, int n)
{
    char err[512];
    if (profile_load_text(v, text, "test.ini", sets, n, err, sizeof(err)) != 0) {
        print_error("%s\n", err);
        fail();
    }
}

static double sim_energy(const struct ev_vehicle *v, const double *speed, const double *elev,
                         size_t n, struct ev_sim_result *out)
{
    struct ev_route r = {speed, elev, n, 1.0};
    struct ev_sim_opts o = {EV_STOP_CYCLES, 1, 0.0, 0};
    struct ev_sim_result res;
    assert_int_equal(ev_sim_route(v, &r, &o, NULL, NULL, &res), 0);
    if (out)
        *out = res;
    return res.energy_kwh;
}

/* The cycle files: UDDS is 1369 s and 7.45 mi (the issue; EPA), and ch. 5 Table 1's
 * distances for the others. */
static void cycle_distances(void **state)
{
    static const struct {
        const char *name;
        double mi, tol_mi;
        size_t seconds;
    } c[] = {
        {"udds", 7.45, 0.01, 1369}, {"nedc", 6.84, 0.07, 1179}, {"ftp75", 11.0, 0.1, 1874},
        {"sfuds", 1.92, 0.02, 360}, {"csc", 6.68, 0.07, 1780}, {"nycc", 1.18, 0.01, 598},
        {"hwfet", 10.26, 0.01, 765}, {"us06", 8.01, 0.01, 600},
    };
    (void)state;
    for (size_t i = 0; i < sizeof(c) / sizeof(c[0]); i++) {
        struct route_data r;
        char err[256];
        double m = 0.0;
        assert_int_equal(route_load_cycle(c[i].name, &r, err, sizeof(err)), 0);
        assert_int_equal(r.n - 1, c[i].seconds);
        for (size_t k = 1; k < r.n; k++)
            m += 0.5 * (r.speed_mps[k - 1] + r.speed_mps[k]);
        assert_near(m / EV_MI_TO_M, c[i].mi, c[i].tol_mi);
        route_free(&r);
    }
}

/* Energy conservation on a flat route at constant speed, by hand: from rest to 15 m/s in the
 * first second, then 15 m/s for 600 s. Wheel work = kinetic energy + drag and rolling work
 * (drag at the step's mean speed); battery energy = wheel work / (eta_t eta_m). */
static void energy_by_hand_flat_constant_speed(void **state)
{
    static struct ev_vehicle v;
    double speed[602], m = 1200.0, eta = pow(0.99, 3.0) * 0.9, rho = 1.225;
    double drag1 = 0.5 * rho * 2.0 * 0.3 * 7.5 * 7.5, drag = 0.5 * rho * 2.0 * 0.3 * 15 * 15;
    double roll = 0.01 * m * 9.81, wheel_j, dist_m;
    struct ev_sim_result res;
    (void)state;
    load(&v, plain_profile, NULL, 0);
    speed[0] = 0.0;
    for (int i = 1; i < 602; i++)
        speed[i] = 15.0;
    wheel_j = 0.5 * m * 15.0 * 15.0 + (drag1 + roll) * 7.5 + (drag + roll) * 15.0 * 600.0;
    dist_m = 7.5 + 15.0 * 600.0;
    assert_near(sim_energy(&v, speed, NULL, 602, &res), wheel_j / eta / 3.6e6, 1e-9);
    assert_near(res.range_mi, dist_m / EV_MI_TO_M, 1e-9);
    /* SOC: 100 % less the charge (k = 1): energy / 360 V / 100 Ah */
    assert_near(res.ending_soc_pct, 100.0 - 100.0 * wheel_j / eta / 360.0 / 3600.0 / 100.0, 1e-9);
    assert_near(res.accessory_kwh, 0.0, 0.0);
}

/* With battery resistance the terminal energy is unchanged and more charge is drawn:
 * I from Eq. 18 at constant power. */
static void resistance_draws_more_charge(void **state)
{
    static struct ev_vehicle v;
    const char *sets[] = {"battery.cell_resistance_ohm=0.05"};
    double speed[302];
    struct ev_sim_result a, b;
    (void)state;
    speed[0] = 15.0;
    for (int i = 0; i < 302; i++)
        speed[i] = 15.0;
    speed[0] = 0.0;
    load(&v, plain_profile, NULL, 0);
    sim_energy(&v, speed, NULL, 302, &a);
    load(&v, plain_profile, sets, 1);
    sim_energy(&v, speed, NULL, 302, &b);
    assert_near(a.energy_kwh, b.energy_kwh, 1e-12);
    assert_true(b.ending_soc_pct < a.ending_soc_pct);
}

/* Property: more mass never uses less energy (random routes, seeded). */
static void more_mass_never_less_energy(void **state)
{
    static struct ev_vehicle v;
    double speed[400], elev[400];
    unsigned seed = 12345;
    (void)state;
    for (int trial = 0; trial < 40; trial++) {
        double e_prev = -1.0, sp = 0.0, el = 250.0;
        for (int i = 0; i < 400; i++) {
            seed = seed * 1103515245u + 12345u;
            sp += ((double)(seed >> 16 & 0x7fff) / 32767.0 - 0.5) * 3.0;
            if (sp < 0.0)
                sp = 0.0;
            if (sp > 30.0)
                sp = 30.0;
            el += ((double)(seed >> 8 & 0xff) / 255.0 - 0.5) * 0.8;
            speed[i] = (i == 0 || i == 399) ? 0.0 : sp;
            elev[i] = el;
        }
        for (double mass = 800; mass <= 2400; mass += 400) {
            char set[64];
            const char *sets[] = {set, "model.battery=peukert"};
            double e;
            snprintf(set, sizeof(set), "vehicle.mass_unloaded_kg=%g", mass);
            load(&v, plain_profile, sets, 2);
            e = sim_energy(&v, speed, elev, 400, NULL);
            assert_true(e >= e_prev - 1e-12);
            e_prev = e;
        }
    }
}

/* Property: a tailwind never uses more than the same headwind, and calm lies between. */
static void tailwind_not_more_than_headwind(void **state)
{
    static struct ev_vehicle v;
    struct route_data r;
    char err[256];
    (void)state;
    assert_int_equal(route_load_cycle("hwfet", &r, err, sizeof(err)), 0);
    for (double w = 1.0; w <= 9.0; w += 2.0) {
        char ws[64];
        const char *head[] = {ws, "environment.wind_angle_deg=180"};
        const char *tail[] = {ws, "environment.wind_angle_deg=0"};
        double eh, et, ec;
        snprintf(ws, sizeof(ws), "environment.wind_mps=%g", w);
        load(&v, plain_profile, head, 2);
        eh = sim_energy(&v, r.speed_mps, r.elevation_m, r.n, NULL);
        load(&v, plain_profile, tail, 2);
        et = sim_energy(&v, r.speed_mps, r.elevation_m, r.n, NULL);
        load(&v, plain_profile, NULL, 0);
        ec = sim_energy(&v, r.speed_mps, r.elevation_m, r.n, NULL);
        assert_true(et <= ec && ec <= eh);
    }
    route_free(&r);
}

struct rec {
    double max_i, min_v_diff;
    int bad_grid, steps;
    double acc_w_stopped_late, acc_w_stopped_early;
};

static void record(void *ctx, int cycle, const struct ev_state *s, const struct ev_step_out *o)
{
    struct rec *r = ctx;
    double k;
    (void)cycle;
    (void)s;
    if (o->i_batt_a > r->max_i)
        r->max_i = o->i_batt_a;
    if (o->v_mps < o->v_target_mps - 1e-9) {
        /* reduced speeds sit on the 0.1 m/s grid below the target */
        k = (o->v_target_mps - o->v_mps) / 0.1;
        if (fabs(k - floor(k + 0.5)) > 1e-6 && o->v_mps > 0.0)
            r->bad_grid++;
    }
    r->steps++;
}


struct lim_rec {
    double max_v, min_i, max_rpm_in_first;
    int regen_clipped, gears_seen;
};

static void lim_record(void *ctx, int cycle, const struct ev_state *s, const struct ev_step_out *o)
{
    struct lim_rec *r = ctx;
    (void)cycle;
    (void)s;
    if (o->v_mps > r->max_v)
        r->max_v = o->v_mps;
    if (o->i_batt_a < r->min_i)
        r->min_i = o->i_batt_a;
    if (o->limited & EV_LIMIT_REGEN)
        r->regen_clipped++;
    r->gears_seen |= 1 << o->gear;
    if (o->gear == 0 && o->motor_speed_rpm > r->max_rpm_in_first)
        r->max_rpm_in_first = o->motor_speed_rpm;
}
/* The current limit (ch. 4): the speed is lowered in 0.1 m/s steps until the current holds. */
static void current_limit_lowers_speed(void **state)
{
    static struct ev_vehicle v;
    const char *sets[] = {"motor.current_limit_a=60"};
    struct route_data r;
    struct ev_route er;
    struct ev_sim_opts o = {EV_STOP_CYCLES, 1, 0, 0};
    struct ev_sim_result res;
    struct rec rec = {0};
    char err[256];
    (void)state;
    assert_int_equal(route_load_cycle("us06", &r, err, sizeof(err)), 0);
    load(&v, plain_profile, sets, 1);
    er.speed_mps = r.speed_mps;
    er.elevation_m = r.elevation_m;
    er.n = r.n;
    er.dt_s = 1.0;
    assert_int_equal(ev_sim_route(&v, &er, &o, record, &rec, &res), 0);
    assert_true(res.limited_steps > 0);
    assert_true(rec.max_i <= 60.0 + 1e-6);
    assert_int_equal(rec.bad_grid, 0);
    assert_true(res.range_mi < res.route_distance_mi);
    /* distance recovery chases the route, but the route as the top speed limit leaves it */
    {
        const char *capped[] = {"route.top_speed_limit_mph=30", "route.distance_recovery=yes"};
        struct ev_sim_result rc;
        load(&v, plain_profile, capped, 2);
        assert_int_equal(ev_sim_route(&v, &er, &o, NULL, NULL, &rc), 0);
        assert_true(rc.range_mi * EV_MI_TO_M <= rc.route_distance_mi * EV_MI_TO_M + 20.0);
        assert_true(rc.route_distance_mi < 8.01);
    }
    /* distance recovery brings the distance back to within the 10 m gap, plus one step */
    {
        const char *sets2[] = {"motor.current_limit_a=60", "route.distance_recovery=yes"};
        struct ev_sim_result res2;
        load(&v, plain_profile, sets2, 2);
        assert_int_equal(ev_sim_route(&v, &er, &o, NULL, NULL, &res2), 0);
        assert_true(res2.range_mi > res.range_mi);
    }
    route_free(&r);
}

/* Regen (Eq. 19): returns energy below 95 % SOC, none above. */
static void regen_returns_energy(void **state)
{
    static struct ev_vehicle v;
    const char *with[] = {"motor.regen_ratio=0.3", "motor.regen_current_limit_a=200",
                          "battery.initial_soc_pct=90"};
    const char *without[] = {"battery.initial_soc_pct=90"};
    const char *full[] = {"motor.regen_ratio=0.3", "motor.regen_current_limit_a=200",
                          "battery.initial_soc_pct=99"};
    struct route_data r;
    char err[256];
    struct ev_sim_result a, b, c;
    (void)state;
    assert_int_equal(route_load_cycle("udds", &r, err, sizeof(err)), 0);
    load(&v, plain_profile, with, 3);
    sim_energy(&v, r.speed_mps, r.elevation_m, r.n, &a);
    load(&v, plain_profile, without, 1);
    sim_energy(&v, r.speed_mps, r.elevation_m, r.n, &b);
    assert_true(a.regen_kwh > 0.0);
    assert_near(b.regen_kwh, 0.0, 0.0);
    assert_true(a.energy_kwh < b.energy_kwh);
    /* at 99 % the pack stays above 95 % on one UDDS (~1.5 kWh of 36): no regen at all */
    load(&v, plain_profile, full, 3);
    sim_energy(&v, r.speed_mps, r.elevation_m, r.n, &c);
    assert_near(c.regen_kwh, 0.0, 0.0);
    route_free(&r);
}

/* Idle-off (section 3.9): after 60 s stopped the accessories are off until it moves. */
static void idle_off_after_a_minute(void **state)
{
    static struct ev_vehicle v;
    const char *on[] = {"accessories.total_w=1000"};
    const char *off[] = {"accessories.total_w=1000", "accessories.idle_off=yes"};
    double speed[301] = {0};
    struct ev_sim_result a, b;
    (void)state;
    load(&v, plain_profile, on, 1);
    sim_energy(&v, speed, NULL, 301, &a);
    load(&v, plain_profile, off, 2);
    sim_energy(&v, speed, NULL, 301, &b);
    assert_near(a.accessory_kwh, 1000.0 * 300.0 / 3.6e6, 1e-12);
    /* steps 1..60 run the accessories (the counter reaches 60 s after the 60th), then off */
    assert_near(b.accessory_kwh, 1000.0 * 60.0 / 3.6e6, 1e-12);
}

/* Termination: cycle count stops at the 10 % floor; SOC limit stops at the limit. */
static void termination_rules(void **state)
{
    static struct ev_vehicle v;
    const char *small[] = {"battery.cell_capacity_ah=5"};
    struct route_data r;
    struct ev_route er;
    struct ev_sim_opts cyc = {EV_STOP_CYCLES, 50, 0, 0}, soc = {EV_STOP_SOC, 0, 35.0, 0};
    struct ev_sim_result res;
    char err[256];
    (void)state;
    assert_int_equal(route_load_cycle("udds", &r, err, sizeof(err)), 0);
    er.speed_mps = r.speed_mps;
    er.elevation_m = r.elevation_m;
    er.n = r.n;
    er.dt_s = 1.0;
    load(&v, plain_profile, small, 1);
    assert_int_equal(ev_sim_route(&v, &er, &cyc, NULL, NULL, &res), 0);
    assert_int_equal(res.reason, EV_STOPPED_SOC_FLOOR);
    assert_true(res.ending_soc_pct <= 10.0 && res.ending_soc_pct > 9.5);
    assert_true(res.cycles_complete < 50.0);
    assert_int_equal(ev_sim_route(&v, &er, &soc, NULL, NULL, &res), 0);
    assert_int_equal(res.reason, EV_STOPPED_SOC_LIMIT);
    assert_true(res.ending_soc_pct <= 35.0 && res.ending_soc_pct > 34.5);
    /* cycles complete counts time: whole cycles plus the fraction of the last one's steps */
    assert_near(res.duration_s, res.cycles_complete * 1369.0, 1e-6);
    route_free(&r);
}

/* Shadow mode (no limits) follows the target whatever it costs. */
static void shadow_mode_follows_target(void **state)
{
    static struct ev_vehicle v;
    const char *sets[] = {"motor.current_limit_a=10"};
    struct ev_derived d;
    struct ev_state s;
    struct ev_step_in in = {
        .dt_s = 1.0, .v_target_mps = 20.0, .mass_kg = 1200.0, .air_density_kg_m3 = 1.225};
    struct ev_step_out o;
    (void)state;
    load(&v, plain_profile, sets, 1);
    assert_int_equal(ev_derive(&v, &d), 0);
    ev_state_init(&v, &d, &s);
    ev_step(&v, &d, &s, &in, &o);
    assert_near(o.v_mps, 20.0, 0.0);
    assert_true(o.i_batt_a > 10.0);
    ev_state_init(&v, &d, &s);
    in.apply_limits = 1;
    ev_step(&v, &d, &s, &in, &o);
    assert_true(o.v_mps < 20.0);
    assert_true(o.limited & EV_LIMIT_CURRENT);
}

/* Payload (Eqs. 32-34): constant adds mass; linearly decreasing uses less than constant. */
static void payload_options(void **state)
{
    static struct ev_vehicle v;
    const char *constant[] = {"vehicle.payload_kg=300"};
    const char *decreasing[] = {"vehicle.payload_kg=300", "vehicle.payload_profile=decreasing"};
    struct route_data r;
    char err[256];
    double e0, ec, ed;
    (void)state;
    assert_int_equal(route_load_cycle("udds", &r, err, sizeof(err)), 0);
    load(&v, plain_profile, NULL, 0);
    e0 = sim_energy(&v, r.speed_mps, r.elevation_m, r.n, NULL);
    load(&v, plain_profile, constant, 1);
    ec = sim_energy(&v, r.speed_mps, r.elevation_m, r.n, NULL);
    load(&v, plain_profile, decreasing, 2);
    ed = sim_energy(&v, r.speed_mps, r.elevation_m, r.n, NULL);
    assert_true(e0 < ed && ed < ec);
    route_free(&r);
}

/* Performance (Eqs. 27-31) against hand calculations on the plain vehicle with a torque
 * curve: constant 200 N m, no speed limit, no current limit. */
static void performance_by_hand(void **state)
{
    static struct ev_vehicle v;
    struct ev_perf_result p;
    double t[1], f, m = 1200.0, a, sp[1] = {1.0};
    (void)state;
    load(&v, plain_profile, NULL, 0);
    v.motor.use_map = 0;
    v.motor.torque_max.n = 1;
    v.motor.torque_max.y[0] = 200.0;
    /* Thrust 200 * 8 * 0.970299 / 0.3 = 5174.9 N, rolling 117.7 N: 0 -> 1 m/s takes about
     * m / (F - F_rr) (drag is negligible below 1 m/s). */
    f = 200.0 * 8.0 * pow(0.99, 3.0) / 0.3;
    a = (f - 0.01 * m * 9.81) / m;
    ev_perf_accel_run(&v, 0.0, 0.001, 120.0, sp, t, 1);
    assert_near(t[0], 1.0 / a, 0.002);
    /* maximum grade: tan of the largest 0.1 degree step where F > m g (sin + 0.01 cos) */
    assert_int_equal(ev_performance(&v, &p), 0);
    {
        double best = 0.0;
        for (double deg = 0.0; deg < 60.0; deg += 0.1) {
            double th = deg * EV_PI / 180.0;
            if (f <= m * 9.81 * (sin(th) + 0.01 * cos(th)))
                break;
            best = deg;
        }
        assert_near(p.max_grade_pct, 100.0 * tan(best * EV_PI / 180.0), 1e-6);
    }
    assert_true(p.t_0_30_s < p.t_0_50_s);
    assert_true(p.t_0_30_s < p.t_0_30_grade4_s && p.t_0_30_grade4_s < p.t_0_30_grade6_s);
    /* a constant-efficiency motor (no torque curve) is grip-limited: mu = 1 on the slope */
    {
        struct ev_perf_result q;
        load(&v, plain_profile, NULL, 0);
        assert_int_equal(ev_performance(&v, &q), 0);
        assert_true(q.max_grade_pct > 90.0 && q.max_grade_pct <= 100.0);
    }
    /* Top speed: drag and rolling balance the 200 N m thrust: 0.5 rho A cd v^2 + mu m g = F */
    assert_near(p.top_speed_mph,
                sqrt((f - 0.01 * m * 9.81) / (0.5 * 1.225 * 2.0 * 0.3)) / EV_MPH_TO_MPS, 0.05);
}

/* The presets simulate, and the Beetle's performance is near the thesis's Figure 14 where the
 * model allows (the motor map is an approximation: see docs/model.md). */
static void presets_simulate(void **state)
{
    static struct ev_vehicle v;
    const char *names[] = {"vw-beetle", "gmc-jimmy"};
    struct route_data r;
    char err[512];
    (void)state;
    assert_int_equal(route_load_cycle("udds", &r, err, sizeof(err)), 0);
    for (int i = 0; i < 2; i++) {
        struct ev_sim_result res;
        struct ev_perf_result p;
        assert_int_equal(profile_load(&v, names[i], NULL, 0, err, sizeof(err)), 0);
        assert_true(sim_energy(&v, r.speed_mps, r.elevation_m, r.n, &res) > 0.0);
        assert_true(res.wh_per_mi > 150.0 && res.wh_per_mi < 600.0);
        assert_int_equal(ev_performance(&v, &p), 0);
        assert_true(isfinite(p.top_speed_mph) && isfinite(p.t_0_30_s));
    }
    assert_int_equal(profile_load(&v, "vw-beetle", NULL, 0, err, sizeof(err)), 0);
    {
        struct ev_perf_result p;
        ev_performance(&v, &p);
        assert_near(p.top_speed_mph, 62.5, 5.0); /* Figure 14: 62.5 mph */
        assert_true(isnan(p.t_0_70_s));          /* Figure 14: 0-70 never reached ("0") */
    }
    route_free(&r);
}

/* Top speed limit (section 3.6) clips the route; the regen current limit clips charging;
 * a GVWR payload fills the margin (Eq. 34); a multi-speed gearbox shifts during a cycle. */
static void limits_payload_and_gears(void **state)
{
    static struct ev_vehicle v;
    const char *top[] = {"route.top_speed_limit_mph=40"};
    const char *regen[] = {"motor.regen_ratio=1", "motor.regen_current_limit_a=20",
                           "battery.initial_soc_pct=80"};
    const char *gvwr[] = {"vehicle.gvwr_kg=1700", "vehicle.payload_pct_gvwr=50"};
    const char *gears[] = {"drivetrain.gear_ratios=3,1.5", "drivetrain.shift_rpm=3000",
                           "drivetrain.final_drive=4"};
    struct route_data r;
    struct ev_route er;
    struct ev_sim_opts o = {EV_STOP_CYCLES, 1, 0, 0};
    struct ev_sim_result res;
    struct lim_rec rec;
    char err[256];
    (void)state;
    assert_int_equal(route_load_cycle("us06", &r, err, sizeof(err)), 0);
    er.speed_mps = r.speed_mps;
    er.elevation_m = r.elevation_m;
    er.n = r.n;
    er.dt_s = 1.0;

    memset(&rec, 0, sizeof(rec));
    load(&v, plain_profile, top, 1);
    assert_int_equal(ev_sim_route(&v, &er, &o, lim_record, &rec, &res), 0);
    assert_true(rec.max_v <= 40 * EV_MPH_TO_MPS + 1e-9);
    assert_true(rec.max_v > 39 * EV_MPH_TO_MPS);

    memset(&rec, 0, sizeof(rec));
    load(&v, plain_profile, regen, 3);
    assert_int_equal(ev_sim_route(&v, &er, &o, lim_record, &rec, &res), 0);
    assert_near(rec.min_i, -20.0, 1e-9);
    assert_true(rec.regen_clipped > 0);

    load(&v, plain_profile, gvwr, 2);
    /* margin: 1700 - 1000 - 200 - 0 passengers = 500 kg, half of it */
    assert_near(v.body.payload_kg, 250.0, 1e-9);
    {
        /* a GVWR below the car's own 1200 kg leaves no margin: no payload, not a negative one
         * (issue 23) */
        const char *light[] = {"vehicle.gvwr_kg=1100", "vehicle.payload_pct_gvwr=50"};
        load(&v, plain_profile, light, 2);
        assert_near(v.body.payload_kg, 0.0, 1e-12);
        assert_near(ev_vehicle_mass_kg(&v), 1200.0, 1e-9);
    }

    memset(&rec, 0, sizeof(rec));
    load(&v, plain_profile, gears, 3);
    assert_int_equal(ev_sim_route(&v, &er, &o, lim_record, &rec, &res), 0);
    assert_true(rec.gears_seen == 3); /* both gears used: bit 0 and bit 1 */
    assert_true(rec.max_rpm_in_first <= 3000.0 * 1.2);
    route_free(&r);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(cycle_distances),
        cmocka_unit_test(energy_by_hand_flat_constant_speed),
        cmocka_unit_test(resistance_draws_more_charge),
        cmocka_unit_test(more_mass_never_less_energy),
        cmocka_unit_test(tailwind_not_more_than_headwind),
        cmocka_unit_test(current_limit_lowers_speed),
        cmocka_unit_test(regen_returns_energy),
        cmocka_unit_test(idle_off_after_a_minute),
        cmocka_unit_test(termination_rules),
        cmocka_unit_test(shadow_mode_follows_target),
        cmocka_unit_test(payload_options),
        cmocka_unit_test(performance_by_hand),
        cmocka_unit_test(presets_simulate),
        cmocka_unit_test(limits_payload_and_gears),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}

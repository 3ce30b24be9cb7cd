/* loop_guard: the guard rails (physical bounds, exact runs) and the capacity's candidate. */
#include <math.h>
#include <stdint.h>
#include <stdio.h> /* snprintf, for the reason text */
#include <string.h>

#include "battery.h"
#include "forces.h"
#include "loop.h"
#include "loop_int.h"
#include "powertrain.h"
#include "residual.h"
#include "sim.h"
#include "units.h"

/* Physical bounds of each effect relative to the declared car (issue 21; docs/residual.md
 * gives each its reason): a fit that needs more than this is not the declared car with an
 * effect, it is another car or a fault, and is not named. Indexed by column (SW: the
 * accessory's). decl[] keeps the declared figure each bound is relative to. */
void loop_bounds(struct an *A, double v_mean)
{
    const struct ev_vehicle *v = A->v;
    double mass = ev_vehicle_mass_kg(v), f_roll, cda, eta;
    if (v->roadload.enabled) {
        f_roll = v->roadload.a_n + v->roadload.b_n_per_mps * v_mean;
        cda = 2.0 * v->roadload.c_n_per_mps2 / (v->roadload.rho_ref_kg_m3 > 0 ? v->roadload.rho_ref_kg_m3 : 1.225);
    } else {
        f_roll = v->rolling_model == EV_ROLLING_ADVANCED
                     ? ev_force_rolling_grover_n(v->body.tire_pressure_kpa, mass * EV_G_MPS2,
                                                 v->rolling.a_rr, v->rolling.b_rr, v->rolling.d_rr,
                                                 v->rolling.alpha, v->rolling.beta, v_mean)
                     : v->body.crr * mass * EV_G_MPS2;
        cda = (v->aero_model == EV_AERO_ADVANCED ? v->aero.a_d : v->body.cd) * v->body.frontal_area_m2;
    }
    /* the best efficiency anywhere in the chain, battery to wheels */
    eta = ev_drivetrain_efficiency(&v->drivetrain);
    if (v->motor.use_map && v->motor.eff_map.nx > 0) {
        double best = 0.0;
        for (int iy = 0; iy < v->motor.eff_map.ny; iy++)
            for (int ix = 0; ix < v->motor.eff_map.nx; ix++)
                best = fmax(best, v->motor.eff_map.z[iy][ix]);
        eta *= best;
    } else {
        eta *= v->motor.efficiency;
    }
    A->decl[EV_EFFECT_ACCESSORY] = v->accessory_w / 1000.0;
    A->lo_b[EV_EFFECT_ACCESSORY] = -v->accessory_w / 1000.0; /* not below no load */
    A->hi_b[EV_EFFECT_ACCESSORY] = BOUND_ACCESSORY_KW;
    A->decl[EV_EFFECT_MASS] = mass;
    A->lo_b[EV_EFFECT_MASS] = -BOUND_MASS_LESS * mass;
    A->hi_b[EV_EFFECT_MASS] = BOUND_MASS_MORE * mass;
    A->decl[HW] = 0.0;
    A->lo_b[HW] = -BOUND_WIND_MPS;
    A->hi_b[HW] = BOUND_WIND_MPS;
    A->decl[EV_EFFECT_ROLLING] = f_roll;
    A->lo_b[EV_EFFECT_ROLLING] = -BOUND_ROAD_LOAD * f_roll;
    A->hi_b[EV_EFFECT_ROLLING] = BOUND_ROAD_LOAD * f_roll;
    A->decl[EV_EFFECT_DRAG_AREA] = cda;
    A->lo_b[EV_EFFECT_DRAG_AREA] = -BOUND_ROAD_LOAD * cda;
    A->hi_b[EV_EFFECT_DRAG_AREA] = BOUND_ROAD_LOAD * cda;
    A->decl[EV_EFFECT_DRIVETRAIN] = eta;
    A->lo_b[EV_EFFECT_DRIVETRAIN] = BOUND_DRIVETRAIN_LO;
    A->hi_b[EV_EFFECT_DRIVETRAIN] = eta > 0.0 ? BOUND_WHEEL_ETA / eta : 1.0;
    A->decl[EV_EFFECT_REGEN] = v->motor.regen_ratio;
    A->lo_b[EV_EFFECT_REGEN] = 0.0;
    A->hi_b[EV_EFFECT_REGEN] = 1.0;
    A->decl[CL] = 0.0;
    A->lo_b[CL] = 0.0; /* a climate system draws power, it never gives it */
    A->hi_b[CL] = BOUND_CLIMATE_KW_PER_K;
    A->decl[SW] = A->decl[EV_EFFECT_ACCESSORY];
    A->lo_b[SW] = A->lo_b[EV_EFFECT_ACCESSORY];
    A->hi_b[SW] = A->hi_b[EV_EFFECT_ACCESSORY];
}

/* Which bound col's value x presses against, in words, into buf. */
void loop_bound_text(const struct an *A, int col, double x, char *buf, size_t len)
{
    const struct ev_effect_info *ei = ev_effect_info(loop_effect_of(col));
    const char *side = x < A->lo_b[col] ? "at least" : "at most";
    double b = x < A->lo_b[col] ? A->lo_b[col] : A->hi_b[col];
    switch (col) {
    case EV_EFFECT_MASS:
        snprintf(buf, len, "%s = %.4g %s presses against its bound: %s %+.4g kg (%s of the "
                 "declared %.4g kg)", ei->name, x, ei->unit, side, b,
                 x < 0.0 ? "-30 %" : "+100 %", A->decl[col]);
        break;
    case EV_EFFECT_ROLLING:
    case EV_EFFECT_DRAG_AREA:
        snprintf(buf, len, "%s = %.4g %s presses against its bound: %s %+.4g %s (%+.0f %% of "
                 "the declared %s, %.4g %s)", ei->name, x, ei->unit, side, b, ei->unit,
                 (x < 0.0 ? -100.0 : 100.0) * BOUND_ROAD_LOAD,
                 col == EV_EFFECT_ROLLING ? "rolling force at the mean speed" : "C_D A",
                 A->decl[col], ei->unit);
        break;
    case EV_EFFECT_DRIVETRAIN:
        if (x > A->hi_b[col])
            snprintf(buf, len, "%s = %.4g presses against its bound: at most %.4g (the "
                     "declared chain's best %.3f would pass %.2f to the wheels)", ei->name, x,
                     b, A->decl[col], BOUND_WHEEL_ETA);
        else
            snprintf(buf, len, "%s = %.4g presses against its bound: at least %.4g of the "
                     "declared efficiency", ei->name, x, b);
        break;
    case EV_EFFECT_ACCESSORY:
    case SW:
        snprintf(buf, len, "%s = %.4g kW presses against its bound: %s %+.4g kW (%s)", ei->name,
                 x, side, b, x < 0.0 ? "no load at all" : "beyond any accessory");
        break;
    default:
        snprintf(buf, len, "%s = %.4g %s presses against its bound: %s %.4g %s", ei->name, x,
                 ei->unit, side, b, ei->unit);
        break;
    }
}

/* The first value of c outside its bound, in words (an own wind's: the drive's). */
void loop_bound_why(const struct an *A, const struct cand_set *c, char *buf, size_t len)
{
    for (int i = 0; i < c->k; i++) {
        double x = loop_value_of(A, c->cols[i], c->theta[i]);
        if (!(x >= A->lo_b[c->cols[i]] && x <= A->hi_b[c->cols[i]])) {
            loop_bound_text(A, c->cols[i], x, buf, len);
            return;
        }
    }
    snprintf(buf, len, "a drive's own wind presses against its bound: at most %g m/s along "
             "the travel", A->hi_b[HW]);
}

/* Whether every value of c is inside its physical bounds (loop_bounds), each drive's own wind
 * too. */
int loop_physical(const struct an *A, const struct cand_set *c)
{
    for (int i = 0; i < c->k; i++) {
        int col = c->cols[i];
        double x = loop_value_of(A, col, c->theta[i]);
        if (!(x >= A->lo_b[col] && x <= A->hi_b[col]))
            return 0;
    }
    if (c->dw) {
        double mu = loop_wind_mu(A, c, c->theta);
        for (size_t d = 0; d < A->nd; d++)
            if (!(fabs(loop_wind_of(A, d, c, c->theta, mu)) <= A->hi_b[HW]))
                return 0;
    }
    return 1;
}

/* The guard rails on exact runs: the held-out blocks no worse and no drive's held-out energy
 * worse (half a percent); otherwise the weakest effect goes and the rest are refitted, until
 * none is left (the reason written). Returns how many are kept; their figures are X's (1). */
int loop_guard_exact(struct an *A, struct exact *X, const struct cand_set *chosen,
                     struct ev_loop_effect *eff, double *shift, int k, struct ev_loop_report *rep)
{
    int past = 0; /* the rest, refitted without the weakest, went past a bound: drop on */
    for (;;) {
        if (past)
            goto drop;
        for (size_t d = 0; d < A->nd; d++) {
            memcpy(X->eff_d[d], eff, (size_t)k * sizeof(eff[0]));
            X->k_d[d] = k;
            if (A->lodo) { /* each drive predicted from the others' fit (its own wind: none,
                              it is not known before the drive) */
                struct neq rest;
                double th[MAX_SET], sse;
                if (chosen->dw)
                    loop_neq_dw(A, d, &rest);
                else
                    loop_neq_sum(&rest, &A->fit_all, &A->fit[d], -1.0);
                if (loop_neq_fit(&rest, chosen->cols, k, th, &sse, NULL) == 0)
                    for (int i = 0; i < k; i++)
                        X->eff_d[d][i].value =
                            loop_value_of(A, chosen->cols[i], th[i] + shift[i]);
            }
        }
        loop_exact_metrics(A, X->eff_d, X->k_d, &X->held1, X->whole1, &X->blk1, &X->abs1);
        if (X->blk1 <= X->blk0 * (1.0 + 1e-9) &&
            X->abs1 <= X->abs0 + 0.005 * fabs(X->held0.e_meas))
            break;
    drop:
        if (k == 1) {
            if (past) {
                char why[200];
                struct cand_set t = *chosen;
                t.k = 1;
                t.theta[0] = eff[0].value - loop_value_of(A, chosen->cols[0], 0.0);
                loop_bound_why(A, &t, why, sizeof(why));
                snprintf(rep->reason, sizeof(rep->reason),
                         "refitted alone, the best fit is outside the physical bounds: %.180s",
                         why);
            } else {
                snprintf(rep->reason, sizeof(rep->reason),
                         "the fitted %s made the held-out error worse (blocks %+.1f %%, "
                         "energy %+.2f kWh over the drives) and is not named",
                         ev_effect_info(eff[0].effect)->name,
                         (sqrt(X->blk1 / X->blk0) - 1.0) * 100.0, X->abs1 - X->abs0);
            }
            k = 0;
            for (size_t d = 0; d < A->nd; d++)
                X->k_d[d] = 0;
            break;
        }
        k--;
        {
            double th[MAX_SET], sse;
            struct neq all;
            if (chosen->dw)
                loop_neq_dw(A, SIZE_MAX, &all);
            else
                all = A->fit_all;
            if (loop_neq_fit(&all, chosen->cols, k, th, &sse, NULL) == 0) {
                struct cand_set t = *chosen;
                t.k = k;
                for (int i = 0; i < k; i++) {
                    eff[i].value = loop_value_of(A, chosen->cols[i], th[i]);
                    shift[i] = 0.0;
                    t.theta[i] = th[i];
                }
                past = !loop_physical(A, &t); /* what is named stays inside its bounds */
            }
        }
    }
    return k;
}

/* The capacity (ch. 3): the SOC the measured current implies against the measured SOC; the
 * SOC is linear in 1/factor, fitted on the fitting parts of the drives with power, current
 * and SOC. Fills the candidate; significant as the power effects are judged. */
void loop_capacity_candidate(struct an *A, struct ev_candidate *c, double *factor_out)
{
    double sxx = 0, sxy = 0, syy = 0, u = 1.0, sse0_h = 0, sse1_h = 0, sse1_f;
    size_t nf = 0, nh = 0;
    struct ev_derived d;
    c->effect = EV_EFFECT_CAPACITY;
    c->heldout_soc_rmse_pct = (double)NAN;
    *factor_out = (double)NAN;
    if (ev_derive(A->v, &d) != 0)
        return;
    /* per drive: soc_meas - soc0 = -u q, q the Peukert charge from the measured current over
     * the declared capacity; x = q, y = soc0 - soc_meas; u = 1 / factor */
    for (int pass = 0; pass < 2; pass++) {
        for (size_t k = 0; k < A->nd; k++) {
            const struct dw *w = &A->w[k];
            const struct ev_meas *m = w->m;
            double q = 0.0, soc0 = (double)NAN;
            if (w->soc_only || !m->d.soc || !m->d.current_a)
                continue;
            for (size_t i = 0; i < w->n; i++) {
                int held = A->lodo ? 0 : i >= w->n_fit;
                if (!loop_stepped(m, i)) {
                    soc0 = (double)NAN; /* after a gap the SOC counts from where it is */
                    q = 0.0;
                }
                if (!loop_is_valid(m, i) || !isfinite(m->d.soc[i]))
                    continue;
                if (!isfinite(soc0)) {
                    soc0 = m->d.soc[i];
                    q = 0.0;
                    continue;
                }
                if (i > 0 && isfinite(m->d.current_a[i]))
                    q += ev_pack_dcr_ah(&A->v->pack, A->v->battery_model, m->d.current_a[i],
                                        m->d.dt_s) / d.c_total_ah;
                if (pass == 0 && !held) {
                    double y = soc0 - m->d.soc[i];
                    sxx += q * q;
                    sxy += q * y;
                    syy += y * y;
                    nf++;
                } else if (pass == 1 && held) {
                    double r0 = (soc0 - q - m->d.soc[i]) * 100.0;
                    double r1 = (soc0 - u * q - m->d.soc[i]) * 100.0;
                    sse0_h += r0 * r0;
                    sse1_h += r1 * r1;
                    nh++;
                }
            }
        }
        if (pass == 0) {
            if (nf < 30 || !(sxx > 0.0))
                return;
            u = sxy / sxx;
        }
    }
    if (!(u > 0.0))
        return;
    c->fitted = 1;
    c->value = 1.0 / u;
    sse1_f = syy - u * sxy;
    {
        double sse0_f = syy - 2.0 * sxy + sxx; /* u = 1 */
        double s2 = sse1_f > 0.0 ? sse1_f / (double)(nf > 1 ? nf - 1 : 1) : 0.0;
        double n_eff = (double)nf / 60.0; /* SOC samples are far from independent: minutes */
        if (n_eff < 3.0)
            n_eff = 3.0;
        c->stderr_value = sqrt(s2 / sxx) / (u * u) * sqrt((double)nf / n_eff);
        c->delta_bic = sse0_f > 0.0 && sse1_f > 0.0 ? n_eff * log(sse1_f / sse0_f) + log(n_eff) : 0.0;
        c->explained = sse0_f > 0.0 ? 1.0 - sse1_f / sse0_f : 0.0;
    }
    if (nh > 0) {
        c->heldout_soc_rmse_pct = sqrt(sse1_h / (double)nh);
        c->significant = c->delta_bic < -A->o->bic_threshold &&
                         sqrt(sse1_h) < (1.0 - A->o->min_improvement) * sqrt(sse0_h) &&
                         sqrt(sse0_h / (double)nh) - sqrt(sse1_h / (double)nh) > 0.1 &&
                         c->value >= 0.5 && c->value <= 1.5;
    }
    *factor_out = c->value;
}

/* loop_guard: the guard rails (physical bounds, exact runs) and the capacity's candidate. */
#include <math.h>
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

/* Physical bounds of each effect for this vehicle (issue 13's guard rails). */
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
    /* the best efficiency anywhere in the chain: a factor may not lift it above 1 */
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
    A->lo_b[EV_EFFECT_ACCESSORY] = -v->accessory_w / 1000.0 - 0.1; /* not below no load */
    A->hi_b[EV_EFFECT_ACCESSORY] = 50.0;
    A->lo_b[EV_EFFECT_MASS] = -0.9 * mass;
    A->hi_b[EV_EFFECT_MASS] = 3.0 * mass;
    A->lo_b[EV_EFFECT_HEADWIND] = -25.0;
    A->hi_b[EV_EFFECT_HEADWIND] = 25.0;
    A->lo_b[EV_EFFECT_ROLLING] = -f_roll;
    A->hi_b[EV_EFFECT_ROLLING] = 10.0 * f_roll + 500.0;
    A->lo_b[EV_EFFECT_DRAG_AREA] = -cda;
    A->hi_b[EV_EFFECT_DRAG_AREA] = 3.0 * cda + 1.0;
    A->lo_b[EV_EFFECT_DRIVETRAIN] = 0.5;
    A->hi_b[EV_EFFECT_DRIVETRAIN] = eta > 0.0 ? fmin(1.5, 1.0 / eta) : 1.5;
    A->lo_b[EV_EFFECT_REGEN] = 0.0;
    A->hi_b[EV_EFFECT_REGEN] = 1.0;
}

/* Whether every value of c is inside its effect's physical bounds (loop_bounds). */
int loop_physical(const struct an *A, const struct cand_set *c)
{
    for (int i = 0; i < c->k; i++) {
        int e = c->cols[i] == SW ? EV_EFFECT_ACCESSORY : c->cols[i];
        double x = loop_value_of(A, c->cols[i], c->theta[i]);
        if (!(x >= A->lo_b[e] && x <= A->hi_b[e]))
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
    for (;;) {
        for (size_t d = 0; d < A->nd; d++) {
            memcpy(X->eff_d[d], eff, (size_t)k * sizeof(eff[0]));
            X->k_d[d] = k;
            if (A->lodo) { /* each drive predicted from the others' fit */
                struct neq rest;
                double th[MAX_SET], sse;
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
        if (k == 1) {
            snprintf(rep->reason, sizeof(rep->reason),
                     "the fitted %s made the held-out error worse (blocks %+.1f %%, "
                     "energy %+.2f kWh over the drives) and is not named",
                     ev_effect_info(eff[0].effect)->name,
                     (sqrt(X->blk1 / X->blk0) - 1.0) * 100.0, X->abs1 - X->abs0);
            k = 0;
            for (size_t d = 0; d < A->nd; d++)
                X->k_d[d] = 0;
            break;
        }
        k--;
        {
            double th[MAX_SET], sse;
            if (loop_neq_fit(&A->fit_all, chosen->cols, k, th, &sse, NULL) == 0)
                for (int i = 0; i < k; i++) {
                    eff[i].value = loop_value_of(A, chosen->cols[i], th[i]);
                    shift[i] = 0.0;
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

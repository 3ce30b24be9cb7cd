/* vehicle: defaults and mass bookkeeping (ch. 4 section 3.1). */
#include <string.h>

#include "units.h"
#include "vehicle.h"

void ev_vehicle_defaults(struct ev_vehicle *v)
{
    memset(v, 0, sizeof(*v));
    v->aero_model = EV_AERO_TRADITIONAL;
    v->rolling_model = EV_ROLLING_TRADITIONAL;
    v->battery_model = EV_BATTERY_PEUKERT;
    v->drivetrain.n_gears = 1;
    v->drivetrain.gear_ratio[0] = 1.0;
    v->drivetrain.final_drive = 1.0;
    v->drivetrain.downshift_hysteresis_rpm = 500.0;
    v->motor.regen_soc_max = 0.95;
    v->motor.efficiency = 0.9;
    v->pack.series = 1;
    v->pack.parallel = 1;
    v->pack.peukert_k = 1.0;
    v->pack.gamma = 1.0;
    v->pack.cr0_pct = 100.0;
    v->pack.capacity_factor = 1.0;
    v->pack.initial_soc_pct = 99.0;
    v->pack.temperature_c = 25.0;
    v->env.air_density_kg_m3 = EV_RHO_STD_KG_M3;
    v->charger.voltage_v = 230.0;
    v->charger.current_a = 10.0;
    v->charger.efficiency = 0.85;
    v->opt.idle_off_s = 60.0;
    v->opt.soc_floor_pct = 10.0;
}

double ev_vehicle_mass_kg(const struct ev_vehicle *v)
{
    return v->body.mass_unloaded_kg + v->body.battery_mass_kg +
           v->body.passengers * EV_PASSENGER_KG + v->body.payload_kg;
}

double ev_payload_from_gvwr_kg(const struct ev_vehicle *v, double frac)
{
    double margin = v->body.gvwr_kg - v->body.mass_unloaded_kg - v->body.battery_mass_kg -
                    v->body.passengers * EV_PASSENGER_KG;
    return margin > 0.0 ? frac * margin : 0.0;
}

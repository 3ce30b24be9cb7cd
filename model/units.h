/* units: physical constants and unit conversions used across the model. */
#ifndef EVTELEM_UNITS_H
#define EVTELEM_UNITS_H

#define EV_G_MPS2 9.81            /* gravity, as the thesis uses it (ch. 2 Eq. 26) */
#define EV_MPH_TO_MPS 0.44704     /* exact: 1609.344 m / 3600 s */
#define EV_MI_TO_M 1609.344
#define EV_KPH_TO_MPS (1.0 / 3.6)
#define EV_IN_TO_M 0.0254
#define EV_KELVIN_OFFSET 273.15
#define EV_T_REF_K 298.15         /* ch. 3 reference temperature (25 degC, "298 K") */
#define EV_I_REF_A 1.0            /* ch. 3/4 reference current */
#define EV_PASSENGER_KG 75.0      /* ch. 5 Figure 2: "Passengers [75kg each]" */
#define EV_RHO_STD_KG_M3 1.225    /* ISA sea level, 15 degC */
#define EV_R_AIR_J_KGK 287.05     /* specific gas constant of dry air */
#define EV_PI 3.14159265358979323846

#define EV_RADPS_TO_RPM (60.0 / (2.0 * EV_PI))
#define EV_RPM_TO_RADPS (2.0 * EV_PI / 60.0)

#endif

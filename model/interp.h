/* interp: fixed-capacity lookup tables (1-D curves, 2-D maps) with linear and bilinear
 * interpolation, clamped at the edges. Tables live inside the vehicle struct, so the model
 * never allocates. */
#ifndef EVTELEM_INTERP_H
#define EVTELEM_INTERP_H

#define EV_TABLE1_MAX 64
#define EV_TABLE2_MAX 48

struct ev_table1 {
    int n;                     /* points used, 0 = empty table */
    double x[EV_TABLE1_MAX];   /* strictly increasing */
    double y[EV_TABLE1_MAX];
};

struct ev_table2 {
    int nx, ny;                               /* 0 = empty map */
    double x[EV_TABLE2_MAX];                  /* strictly increasing (columns) */
    double y[EV_TABLE2_MAX];                  /* strictly increasing (rows) */
    double z[EV_TABLE2_MAX][EV_TABLE2_MAX];   /* z[row iy][column ix] */
};

/* Linear interpolation in t; x outside [x0, x_{n-1}] takes the end value.
 * Example: t = {x: 0, 10; y: 0, 100}: ev_table1_eval(&t, 2.5) == 25. */
double ev_table1_eval(const struct ev_table1 *t, double x);

/* Bilinear interpolation in m at (x, y), clamped to the map's edges. */
double ev_table2_eval(const struct ev_table2 *m, double x, double y);

/* 1 if the axes are strictly increasing and every value finite, else 0. */
int ev_table1_valid(const struct ev_table1 *t);
int ev_table2_valid(const struct ev_table2 *m);

#endif

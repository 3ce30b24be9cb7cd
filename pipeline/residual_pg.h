/* residual_pg: a session of the fleet's central archive (PostgreSQL) as the residual
 * analysis's input, for `evtelem residual --pg CONNINFO --vehicle-id ID --session N`: the same
 * struct residual_in that residual_in_db() fills from a car's archive, from the same 1 Hz
 * comparison rows (one-second means of the full-rate rows evtelem push sent; without those,
 * of the live snapshots evtelem collect stored, with a note on stderr).
 * Ownership: as residual_in.h (residual_in_free). */
#ifndef EVTELEM_RESIDUAL_PG_H
#define EVTELEM_RESIDUAL_PG_H

#include <stdint.h>
#include <stdio.h>

#include "residual_in.h"

int residual_in_pg(struct residual_in *in, const char *conninfo, const char *vehicle_id,
                   int64_t session, char *err, size_t len);

/* The session as the thesis's comparison file (what `evtelem export --format comparison`
 * writes for a car's archive). Returns 0, or -1 with a message in err. */
int residual_pg_comparison(const char *conninfo, const char *vehicle_id, int64_t session,
                           FILE *f, char *err, size_t len);

/* The profile spec the session ran with ("" when unknown) and its overrides (*sets_text
 * malloc'd, NULL when none), as evtelem push copied them. Returns 0, or -1 with err. */
int residual_pg_profile(const char *conninfo, const char *vehicle_id, int64_t session,
                        char *profile, size_t plen, char **sets_text, char *err, size_t len);

#endif

/* residual_pg: a session of the fleet's central archive (PostgreSQL) as the residual loop's
 * input, for `evtelem residual --pg CONNINFO --vehicle-id ID --session N`: the same struct
 * drive that drive_read_db() fills from a car's archive (evtelem push's full-rate rows; without
 * those, the live snapshots evtelem collect stored, with a note on stderr).
 * Ownership: as drive.h (drive_free). */
#ifndef EVTELEM_RESIDUAL_PG_H
#define EVTELEM_RESIDUAL_PG_H

#include <stdint.h>
#include <stdio.h>

#include "drive.h"

/* Reads a session of the central archive into dr: evtelem push's full-rate rows on their own
 * grid, every channel drive_read_db reads from a car's archive; without them the 1 Hz
 * snapshots evtelem collect stored (said on stderr). Returns 0, or -1 with err. */
int drive_read_pg(struct drive *dr, const char *conninfo, const char *vehicle_id,
                  int64_t session, char *err, size_t len);

/* The profile spec the session ran with ("" when unknown) and its overrides (*sets_text
 * malloc'd, NULL when none), as evtelem push copied them. Returns 0, or -1 with err. */
int residual_pg_profile(const char *conninfo, const char *vehicle_id, int64_t session,
                        char *profile, size_t plen, char **sets_text, char *err, size_t len);

#endif

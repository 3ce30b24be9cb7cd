/* residual_in: a measured drive as the residual analysis's input (model/residual.h), from the
 * thesis's comparison file or from a session of the archive, shared by `evtelem residual` and
 * evtelemd's live effect. Ownership: the input owns its route and arrays (residual_in_free). */
#ifndef EVTELEM_RESIDUAL_IN_H
#define EVTELEM_RESIDUAL_IN_H

#include <stdint.h>

#include "residual.h"
#include "route.h"

struct residual_in {
    struct route_data route;
    double *power_w, *soc, *current_a;
    struct ev_drive d;          /* points into the above */
    char source[600];           /* the file, or "DB session N", for messages */
};

/* Loads and checks (8 columns, at least 120 rows at 1 Hz). Returns 0, or -1 with a
 * "file[:line]: why" message in err. */
int residual_in_file(struct residual_in *in, const char *path, char *err, size_t len);
int residual_in_db(struct residual_in *in, const char *db_path, int64_t session, char *err,
                   size_t len);
void residual_in_free(struct residual_in *in);

#endif

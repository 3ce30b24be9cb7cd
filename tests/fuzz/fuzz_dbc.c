/* fuzz_dbc: the DBC loader on arbitrary text; loaded databases decode a few payloads. */
#include <stdlib.h>
#include <string.h>

#include "dbc.h"
#include "fuzz.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    dbc_db *db = NULL;
    dbc_error err;
    dbc_status st = dbc_load((const char *)data, size, "fuzz.dbc", &db, &err);
    if (st != DBC_OK) {
        if (db || strlen(err.text) >= sizeof err.text)
            abort();
        return 0;
    }
    size_t nmax = dbc_max_signals(db);
    dbc_value *vals = malloc((nmax ? nmax : 1) * sizeof *vals);
    uint8_t ones[64], zeros[64];
    memset(ones, 0xFF, sizeof ones);
    memset(zeros, 0, sizeof zeros);
    for (size_t i = 0; vals && i < dbc_message_count(db) && i < 64; i++) {
        const dbc_message *m = dbc_message_at(db, i);
        if (!m->pseudo && dbc_find(db, m->id, m->extended) == NULL)
            abort(); /* every real message can be found (the last of duplicates wins) */
        dbc_decode(m, ones, m->length, 0, vals);
        dbc_decode(m, zeros, 64, DBC_ALLOW_LONG, vals);
        dbc_decode(m, data, size < 64 ? size : 64, DBC_ALLOW_LONG | DBC_ALLOW_TRUNCATED, vals);
        for (size_t k = 0; k < m->n_signals; k++)
            dbc_choice_name(&m->signals[k], 0);
    }
    free(vals);
    dbc_free(db);
    return 0;
}

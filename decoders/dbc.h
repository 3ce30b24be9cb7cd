/* dbc: load a Vector DBC text into a read-only database and decode CAN frames with it. Pure. */
#ifndef EVTELEM_DBC_H
#define EVTELEM_DBC_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

/*
 * Grammar accepted (one statement per line unless noted; keywords are case-sensitive):
 *
 *   VERSION "text"                                  optional, like every header line
 *   NS_ : <indented keyword list>                   skipped
 *   BS_: [baud : btr1 , btr2]                        skipped
 *   BU_: node node ...
 *   VAL_TABLE_ name 0 "Off" 1 "On" ;                 kept (dbc_value_table_*)
 *   BO_ <id> <name> : <length bytes 0..64> [sender]
 *    SG_ <name> [M | mN | mNM] : <start>|<len>@<0 Motorola|1 Intel><+ unsigned|- signed>
 *        (<factor>,<offset>) [<min>|<max>] "<unit>" receiver{,receiver}
 *   CM_ [BU_ node | BO_ id | SG_ id signal | EV_ var] "comment" ;      may span lines
 *   BA_ "GenMsgCycleTime" BO_ <id> <ms> ;             other BA_ values are skipped
 *   VAL_ <id> <signal> 0 "Off" 1 "On" ;               signal choices
 *   SIG_VALTYPE_ <id> <signal> : <1 float32 | 2 float64> ;
 *   SG_MUL_VAL_ <id> <signal> <switch> 0-3, 5-5 ;     extended multiplexing
 *   BA_DEF_*, BA_REL_, EV_, ENVVAR_DATA_, SGTYPE_*, SIG_GROUP_, SIG_TYPE_REF_, BO_TX_BU_,
 *   CAT_*, FILTER, BU_*_REL_ ... ;                    parsed as tokens up to ';' and skipped
 *
 * Example:
 *   BO_ 2566852847 NETGAIN_STATUS: 8 NETGAIN
 *    SG_ PackVoltage : 0|16@1+ (0.1,0) [0|6553.5] "V" EVTELEM
 *
 * Line ends may be LF or CRLF; bytes >= 0x80 are accepted in strings and names (strings that are
 * not valid UTF-8 are taken as Latin-1 and converted to UTF-8). A file may start directly with
 * BO_ (no header).
 *
 * Ids: bit 31 of the BO_ id marks a 29-bit extended id. An id above 0x7FF without bit 31 cannot
 * be an 11-bit id; it is taken as a 29-bit extended id (what such a file's author meant, e.g.
 * opendbc's fca_giorgio.dbc) and counted in dbc_db_warnings(). An id with bit 31 whose low 31 bits
 * exceed 29 bits (Vector's VECTOR__INDEPENDENT_SIG_MSG 0xC0000000) is a pseudo message: kept in
 * the list, never matched by dbc_find(). Ids above 0x1FFFFFFF without bit 31 are load errors.
 *
 * Signal bit numbering: Intel (@1) start is the least significant bit, bit i of the payload
 * being bit i%8 of byte i/8; Motorola (@0) start is the most significant bit in the same
 * "sawtooth" numbering (byte 0 holds bits 7..0, byte 1 bits 15..8), following bits going down
 * within a byte and on to bit 7 of the next byte.
 */

typedef enum {
    DBC_OK = 0,
    DBC_ENOMEM,   /* allocation failed while loading */
    DBC_ESYNTAX,  /* the text is not DBC; see dbc_error */
    DBC_EUNKNOWN, /* no message with that id */
    DBC_ESHORT,   /* payload shorter than the message length */
    DBC_ELONG,    /* payload longer than the message length */
    DBC_EINVAL    /* bad argument */
} dbc_status;

const char *dbc_strerror(dbc_status st);

typedef enum { DBC_VT_INT = 0, DBC_VT_FLOAT32 = 1, DBC_VT_FLOAT64 = 2 } dbc_value_type;

typedef struct {
    int64_t value;
    const char *name; /* UTF-8, owned by the database */
} dbc_choice;

typedef struct {
    uint64_t lo, hi; /* inclusive multiplexer switch values */
} dbc_mux_range;

typedef struct {
    const char *name;       /* owned by the database */
    const char *unit;       /* "" when none */
    const char *comment;    /* NULL when none */
    double factor, offset;  /* physical = raw * factor + offset */
    double minimum, maximum;
    uint16_t start_bit;     /* as written in the DBC (see numbering above) */
    uint8_t length_bits;    /* 1..64 */
    bool little_endian;     /* @1 */
    bool is_signed;         /* - */
    bool is_multiplexer;    /* M: other signals depend on this one's raw value */
    uint8_t value_type;     /* dbc_value_type */
    int32_t mux_switch;     /* index of the switch signal in the message, -1 if always present */
    size_t n_mux_ranges;
    const dbc_mux_range *mux_ranges;
    size_t n_choices;
    const dbc_choice *choices;
    uint16_t need_bytes;    /* payload bytes needed to extract this signal */
} dbc_signal;

typedef struct {
    uint32_t id;            /* 11 or 29 bits, without the DBC's bit 31 */
    bool extended;
    bool pseudo;            /* VECTOR__INDEPENDENT_SIG_MSG and the like: never decoded */
    const char *name;
    const char *sender;     /* "" when none */
    const char *comment;    /* NULL when none */
    uint8_t length;         /* bytes, 0..64 */
    int32_t cycle_time_ms;  /* from BA_ "GenMsgCycleTime", -1 when not given */
    size_t n_signals;
    const dbc_signal *signals;   /* in DBC order */
    const uint16_t *eval_order;  /* n_signals indices: every switch before its dependents */
} dbc_message;

typedef struct dbc_db dbc_db;

typedef struct {
    int line, column;   /* 1-based position of the offending token, 0 when not applicable */
    char text[256];     /* "file:line:column: why" */
} dbc_error;

/* Loads a DBC from text[0..len). filename is only used in error messages (may be NULL).
 * On success *out is a new database owned by the caller (free with dbc_free); on failure *out
 * is NULL and err (if not NULL) says where and why. Nothing is kept of text.
 * Example: dbc_load(buf, n, "netgain.dbc", &db, &err) -> DBC_OK. */
dbc_status dbc_load(const char *text, size_t len, const char *filename, dbc_db **out,
                    dbc_error *err);
void dbc_free(dbc_db *db);

size_t dbc_message_count(const dbc_db *db);
const dbc_message *dbc_message_at(const dbc_db *db, size_t i);
/* Largest n_signals over all messages: the size of a dbc_decode output array. */
size_t dbc_max_signals(const dbc_db *db);
/* Number of accepted oddities (ids over 11 bits without bit 31, references to unknown messages
 * or signals in CM_/VAL_/BA_/SG_MUL_VAL_, signals outside their message, duplicate ids). */
size_t dbc_db_warnings(const dbc_db *db);

/* The message for a frame id (hash lookup), or NULL. id without flags. */
const dbc_message *dbc_find(const dbc_db *db, uint32_t id, bool extended);
const dbc_message *dbc_find_by_name(const dbc_db *db, const char *name);
/* Index of a signal in m->signals, or -1. */
int dbc_signal_index(const dbc_message *m, const char *name);
/* The choice name for a raw value, or NULL. */
const char *dbc_choice_name(const dbc_signal *s, int64_t raw);

size_t dbc_value_table_count(const dbc_db *db);
/* Name of value table i; its choices go to choices and n. */
const char *dbc_value_table_at(const dbc_db *db, size_t i, const dbc_choice **choices, size_t *n);

typedef struct {
    double value;   /* physical: raw * factor + offset */
    double raw;     /* unscaled: sign-extended integer, or the float itself */
    uint64_t bits;  /* the extracted bits, zero-extended */
    bool present;   /* false: multiplexed out, or beyond a truncated payload */
} dbc_value;

enum {
    DBC_ALLOW_TRUNCATED = 1u << 0, /* decode the signals that fit in a short payload */
    DBC_ALLOW_LONG = 1u << 1       /* accept payloads longer than the message length */
};

/* Decodes every signal of m from data[0..len) into out[0..m->n_signals) (caller-owned, DBC
 * order). Never allocates. Returns DBC_ESHORT/DBC_ELONG when len differs from m->length and the
 * matching flag is not set (out is then untouched).
 * Example: NETGAIN_STATUS with 6E 0E ... -> out[0].value 369.4 (PackVoltage). */
dbc_status dbc_decode(const dbc_message *m, const uint8_t *data, size_t len, unsigned flags,
                      dbc_value *out);

/* Extracts one signal's raw bits; false if the payload is too short. */
bool dbc_extract(const dbc_signal *s, const uint8_t *data, size_t len, uint64_t *bits);

#endif

/* cmd_decode: `evtelem decode`, a cantools-decode-like view of a candump log through a DBC. */
#include <errno.h>
#include <inttypes.h>
#include <math.h>
#include <stdarg.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <sqlite3.h>

#include "archive.h"
#include "commands.h"
#include "decoders.h"
#include "fileio.h"
#include "frames.h"
#include "opts.h"
#include "output.h"
#include "sigmap.h"

struct decode_args {
    const char *dbc, *db;
    int64_t session;
    int obd, json, prune, single;
};

#define A struct decode_args
static const struct opt opts[] = {
    {"dbc", 0, OPT_PATH(A, dbc), "FILE",
     "The DBC database. Load errors are reported as FILE:LINE:COLUMN."},
    {"obd", 0, OPT_FLAG(A, obd), NULL,
     "Also reassemble ISO 15765-2 traffic on the OBD-II ids (0x7DF, 0x7E0-0x7EF, 0x18DB33F1, "
     "0x18DAxxF1, 0x18DAF1xx) and decode SAE J1979 mode 01 replies; requests of another "
     "tester are shown too. These ids are then not looked up in the DBC. --dbc may be left "
     "out with --obd."},
    {"json", 0, OPT_FLAG(A, json), NULL,
     "One JSON object per decoded frame and line (see OUTPUT)."},
    {"prune", 0, OPT_FLAG(A, prune), NULL,
     "Shorten choice names by their common prefix (cantools --prune)."},
    {"single-line", 0, OPT_FLAG(A, single), NULL, "Text view: the message on the frame's line."},
    {"db", 0, OPT_PATH(A, db), "FILE",
     "Read the frames of a session of this archive (ingest --raw, evtelemd's [record] frames) "
     "instead of a LOG, as they were read."},
    {"session", 0, OPT_INT(A, session), "N", "The session, with --db.", .min = 1,
     .max = INT64_MAX, .why = "a session id (1, 2, ...)"},
};
#undef A

const struct opt_cmd cmd_decode_opts = {
    "decode", opts, OPT_N(opts),
    "NAME\n"
    "    evtelem decode - decode a candump log with a DBC file (and OBD-II)\n"
    "\n"
    "SYNOPSIS\n"
    "    evtelem decode --dbc FILE [--obd] [--json] [--prune] [--single-line] LOG|-\n"
    "    evtelem decode --obd [--json] LOG|-\n"
    "    evtelem decode --dbc FILE [--obd] [--json] --db ARCHIVE --session N\n"
    "\n"
    "DESCRIPTION\n"
    "    Reads CAN frames from LOG (or standard input for '-') and prints the signals each\n"
    "    frame carries according to the DBC FILE, for checking a new DBC against a capture.\n"
    "    The text view follows `cantools decode`: every input line is echoed; a frame line is\n"
    "    followed by ' ::' and the decoded message, or by the reason it cannot be decoded\n"
    "    (\"Unknown frame id 499 (0x1f3)\", \"Wrong data size: 10 instead of 1 bytes\").\n"
    "\n"
    "INPUT\n"
    "    candump log lines, as written by `candump -l` and read by canplayer:\n"
    "        (1398128223.803317) can0 166#D0320009\n"
    "        (1398128223.803317) can0 18FF10EF#6E0E85FFC4094100 R\n"
    "        (1398128223.803317) can0 123##1AABBCCDD                  (CAN FD)\n"
    "    or candump's screen format, with or without a time stamp in parentheses:\n"
    "        vcan0  0C8   [8]  F0 00 00 00 00 00 00 00\n"
    "    Blank lines and lines starting with '#' are comments. Other lines are echoed\n"
    "    (text) or reported as errors (JSON).\n"
    "\n",
    "OUTPUT\n"
    "    Text: signal values are physical; choices are shown by name; integers when the\n"
    "    signal's factor and offset are integers, else the shortest decimal that reads back\n"
    "    as the same double. Multiplexed signals that are not selected are left out.\n"
    "    JSON (one object per line, a stable contract):\n"
    "        {\"t\": SECONDS, \"iface\": \"can0\", \"id\": NUMBER, \"message\": NAME,\n"
    "         \"signals\": {NAME: NUMBER, ...}[, \"out_of_range\": [NAME, ...]]}\n"
    "        {\"t\": SECONDS, \"error\": \"...\"}        for frames that cannot be decoded\n"
    "    SECONDS is the log's time stamp with its digits, or null for screen-format input;\n"
    "    id is the 11- or 29-bit id without flags; numbers are physical values and choices\n"
    "    appear as their numbers; a value that is not finite is null. out_of_range, when\n"
    "    present, names the signals whose value lies outside the [min|max] the DBC declares\n"
    "    (by more than half a raw step; a range of [0|0] is none): printed as decoded, but\n"
    "    not fed to the pipeline by ingest or evtelemd. OBD-II replies appear\n"
    "    as message \"OBD2_MODE01\" with J1979 names (engine_rpm, vehicle_speed, ...), other\n"
    "    testers' requests as \"OBD2_REQUEST\" with mode and pid0..pid5. ISO-TP first and\n"
    "    consecutive frames produce an object only when the message is complete.\n"
    "\n"
    "EXIT STATUS\n"
    "    0 when the log was read to its end (undecodable frames are not failures), 1 when the\n"
    "    DBC or the log cannot be read or the DBC does not load, 2 for a usage error.\n"
    "\n"
    "EXAMPLES\n"
    "    evtelem decode --dbc decoders/dbc/netgain.dbc drive.log\n"
    "    candump -L can0 | evtelem decode --dbc my.dbc --json -\n"
    "    evtelem decode --obd --json obd-session.log\n",
    NULL};

typedef struct {
    const dbc_db *db;
    uint16_t *order; /* scratch: signal indices in display order */
    bool obd, json, prune, single;
    isotp_rx *rx;
    FILE *out;
    dbc_value *vals; /* scratch: a message's decoded values */
} decode_ctx;

static char *slurp(const char *path, size_t *len)
{
    FILE *f = fopen(path, "rb");
    if (!f)
        return NULL;
    size_t cap = 1 << 16, n = 0;
    char *buf = malloc(cap);
    while (buf) {
        size_t r = fread(buf + n, 1, cap - n, f);
        n += r;
        if (r == 0)
            break;
        if (n == cap) {
            char *nb = realloc(buf, cap * 2);
            if (!nb) {
                free(buf);
                buf = NULL;
                break;
            }
            buf = nb;
            cap *= 2;
        }
    }
    bool err = ferror(f) != 0;
    fclose(f);
    if (err) {
        free(buf);
        return NULL;
    }
    *len = n;
    return buf;
}

/* Shortest "%.*g" that reads back as v, written the way Python's repr writes floats. */
static void fmt_double(double v, char *buf, size_t cap)
{
    if (isnan(v)) {
        snprintf(buf, cap, "nan");
        return;
    }
    if (isinf(v)) {
        snprintf(buf, cap, v > 0 ? "inf" : "-inf");
        return;
    }
    int p;
    for (p = 1; p < 17; p++) {
        snprintf(buf, cap, "%.*g", p, v);
        if (strtod(buf, NULL) == v)
            break;
    }
    snprintf(buf, cap, "%.*g", p, v);
    char *e = strchr(buf, 'e');
    if (e) {
        int ex = atoi(e + 1);
        if (ex >= -4 && ex < 16)
            snprintf(buf, cap, "%.*f", p - 1 - ex > 0 ? p - 1 - ex : 0, v);
    }
    if (!strchr(buf, '.') && !strchr(buf, 'e') && strlen(buf) + 2 < cap)
        strcat(buf, ".0");
}

static bool integral(double x)
{
    return x == floor(x) && fabs(x) < 9.0e15;
}

/* The value as cantools prints it: an integer for integer conversions. */
static void fmt_value(const dbc_signal *s, const dbc_value *v, bool json, char *buf, size_t cap)
{
    if (s->value_type == DBC_VT_INT && integral(s->factor) && integral(s->offset)) {
        unsigned n = s->length_bits;
        if (!s->is_signed && v->bits > (uint64_t)INT64_MAX) {
            if (s->factor == 1 && s->offset == 0) {
                snprintf(buf, cap, "%" PRIu64, v->bits);
                return;
            }
        } else {
            int64_t raw = (int64_t)v->bits;
            if (s->is_signed && n < 64 && ((v->bits >> (n - 1)) & 1u))
                raw = (int64_t)(v->bits | ~((UINT64_C(1) << n) - 1u));
            long double phys = (long double)raw * (long double)s->factor + (long double)s->offset;
            if (fabsl(phys) < 9.0e18L) {
                snprintf(buf, cap, "%" PRId64, (int64_t)phys);
                return;
            }
        }
    }
    if (json && !isfinite(v->value)) {
        snprintf(buf, cap, "null");
        return;
    }
    fmt_double(v->value, buf, cap);
}

/* Length of the common prefix (ending with '_') of a signal's choice names. */
static size_t prune_prefix(const dbc_signal *s)
{
    if (s->n_choices < 2)
        return 0;
    const char *first = s->choices[0].name;
    size_t best = strlen(first);
    for (size_t i = 1; i < s->n_choices; i++) {
        size_t k = 0;
        while (k < best && first[k] && first[k] == s->choices[i].name[k])
            k++;
        best = k;
    }
    while (best > 0 && first[best - 1] != '_')
        best--;
    for (size_t i = 0; i < s->n_choices; i++) {
        const char *rest = s->choices[i].name + best;
        if (!*rest || (*rest >= '0' && *rest <= '9'))
            return 0;
    }
    return best;
}

/* (the one JSON writer's: valid UTF-8 whatever the DBC's names hold) */
static void json_string(FILE *out, const char *s)
{
    out_json_str(out, s);
}

static void json_time(FILE *out, const cd_line *l)
{
    if (l->frac_digits)
        fprintf(out, "%" PRIu64 ".%0*" PRIu32, l->sec, (int)l->frac_digits, l->frac);
    else
        fputs("null", out);
}

#if defined(__GNUC__)
static void json_error(const decode_ctx *c, const cd_line *l, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));
#endif

static void json_error(const decode_ctx *c, const cd_line *l, const char *fmt, ...)
{
    char msg[256];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    fputs("{\"t\": ", c->out);
    if (l) /* (NULL: a line that is not a candump line has no time) */
        json_time(c->out, l);
    else
        fputs("null", c->out);
    fputs(", \"error\": ", c->out);
    json_string(c->out, msg);
    fputs("}\n", c->out);
}

static void json_head(const decode_ctx *c, const cd_line *l, const char *message)
{
    fputs("{\"t\": ", c->out);
    json_time(c->out, l);
    fputs(", \"iface\": ", c->out);
    json_string(c->out, l->iface);
    fprintf(c->out, ", \"id\": %" PRIu32 ", \"message\": ", l->frame.id);
    json_string(c->out, message);
    fputs(", \"signals\": {", c->out);
}

/* cantools lists signals by start bit, counting Motorola start bits from the byte's MSB. */
static unsigned display_key(const dbc_signal *s)
{
    if (s->little_endian)
        return s->start_bit;
    return 8u * (s->start_bit / 8u) + (7u - s->start_bit % 8u);
}

static void display_order(const dbc_message *m, uint16_t *order)
{
    for (size_t i = 0; i < m->n_signals; i++) {
        size_t j = i;
        unsigned k = display_key(&m->signals[i]);
        while (j > 0 && display_key(&m->signals[order[j - 1]]) > k) {
            order[j] = order[j - 1];
            j--;
        }
        order[j] = (uint16_t)i;
    }
}

static void decode_dbc(const decode_ctx *c, const char *line, const cd_line *l, dbc_value *vals)
{
    const cd_frame *f = &l->frame;
    const dbc_message *m = c->db ? dbc_find(c->db, f->id, f->extended) : NULL;
    if (!m) {
        if (c->json)
            json_error(c, l, "Unknown frame id %" PRIu32 " (0x%" PRIx32 ")", f->id, f->id);
        else
            fprintf(c->out, "%s :: Unknown frame id %" PRIu32 " (0x%" PRIx32 ")\n", line, f->id,
                    f->id);
        return;
    }
    dbc_status st = dbc_decode(m, f->data, f->len, 0, vals);
    if (st == DBC_ESHORT || st == DBC_ELONG) {
        if (c->json)
            json_error(c, l, "Wrong data size: %u instead of %u bytes", f->len, m->length);
        else
            fprintf(c->out, "%s :: Wrong data size: %u instead of %u bytes\n", line, f->len,
                    m->length);
        return;
    }
    if (st != DBC_OK) {
        if (c->json)
            json_error(c, l, "%s", dbc_strerror(st));
        else
            fprintf(c->out, "%s :: %s\n", line, dbc_strerror(st));
        return;
    }
    char num[64];
    display_order(m, c->order);
    if (c->json) {
        json_head(c, l, m->name);
        bool first = true;
        for (size_t k = 0; k < m->n_signals; k++) {
            size_t i = c->order[k];
            if (!vals[i].present)
                continue;
            fmt_value(&m->signals[i], &vals[i], true, num, sizeof num);
            if (!first)
                fputs(", ", c->out);
            first = false;
            json_string(c->out, m->signals[i].name);
            fprintf(c->out, ": %s", num);
        }
        fputc('}', c->out);
        /* the values are printed as decoded (as cantools does); those outside the range the
         * DBC declares for them are named, and the pipeline does not use them */
        first = true;
        for (size_t k = 0; k < m->n_signals; k++) {
            size_t i = c->order[k];
            if (!vals[i].present || !sigmap_out_of_range(&m->signals[i], vals[i].value))
                continue;
            fputs(first ? ", \"out_of_range\": [" : ", ", c->out);
            first = false;
            json_string(c->out, m->signals[i].name);
        }
        fputs(first ? "}\n" : "]}\n", c->out);
        return;
    }
    fprintf(c->out, "%s ::%s%s(%s", line, c->single ? " " : "\n", m->name, c->single ? "" : "\n");
    bool first = true;
    for (size_t k = 0; k < m->n_signals; k++) {
        size_t i = c->order[k];
        if (!vals[i].present)
            continue;
        const dbc_signal *s = &m->signals[i];
        const char *choice = NULL;
        if (s->n_choices && s->value_type == DBC_VT_INT)
            choice = dbc_choice_name(s, (int64_t)vals[i].raw);
        if (choice && c->prune)
            choice += prune_prefix(s);
        if (!choice)
            fmt_value(s, &vals[i], false, num, sizeof num);
        if (!first)
            fputs(c->single ? ", " : ",\n", c->out);
        first = false;
        fprintf(c->out, "%s%s: %s", c->single ? "" : "    ", s->name, choice ? choice : num);
    }
    fputs(c->single ? ")\n" : "\n)\n", c->out);
}

/* Returns true when the frame belonged to OBD-II (handled here). */
static bool decode_obd(const decode_ctx *c, const char *line, const cd_line *l)
{
    const cd_frame *f = &l->frame;
    uint8_t ecu;
    if (isotp_classify(f->id, f->extended, &ecu) == ISOTP_ID_OTHER)
        return false;
    isotp_msg m;
    int64_t t_ns = l->frac_digits ? cd_time_ns(l) : 0;
    isotp_status st = isotp_rx_frame(c->rx, f->id, f->extended, f->data, f->len, t_ns, &m);
    if (st == ISOTP_NONE || st == ISOTP_FLOW || st == ISOTP_EABORTED) {
        if (!c->json)
            fprintf(c->out, "%s :: ISO-TP %s\n", line,
                    st == ISOTP_FLOW ? "flow control"
                                     : st == ISOTP_NONE ? "frame (message in progress)"
                                                        : "first frame (previous message lost)");
        return true;
    }
    if (st != ISOTP_DONE) {
        if (c->json)
            json_error(c, l, "ISO-TP: %s", isotp_strerror(st));
        else
            fprintf(c->out, "%s :: ISO-TP: %s\n", line, isotp_strerror(st));
        return true;
    }
    char num[64];
    if (m.kind == ISOTP_ID_REQUEST) {
        if (c->json) {
            json_head(c, l, "OBD2_REQUEST");
            fprintf(c->out, "\"mode\": %u", m.data[0]);
            for (size_t i = 1; i < m.len && i <= 6; i++)
                fprintf(c->out, ", \"pid%zu\": %u", i - 1, m.data[i]);
            fputs("}}\n", c->out);
        } else {
            fprintf(c->out, "%s :: OBD2 request mode %02X", line, m.data[0]);
            for (size_t i = 1; i < m.len; i++)
                fprintf(c->out, " %02X", m.data[i]);
            fputc('\n', c->out);
        }
        return true;
    }
    obd_value v[8];
    size_t n = 0;
    obd_status os = obd_decode_reply(m.data, m.len, v, 8, &n);
    if (os != OBD_OK || n == 0) {
        if (c->json)
            json_error(c, l, "OBD-II: %s (service 0x%02X, %zu bytes)", obd_strerror(os),
                       m.data[0], m.len);
        else
            fprintf(c->out, "%s :: OBD2 ECU %02X: %s (service %02X, %zu bytes)\n", line, m.ecu,
                    obd_strerror(os), m.data[0], m.len);
        return true;
    }
    if (c->json)
        json_head(c, l, "OBD2_MODE01");
    else
        fprintf(c->out, "%s :: OBD2 ECU %02X:", line, m.ecu);
    for (size_t i = 0; i < n; i++) {
        fmt_double(v[i].value, num, sizeof num);
        if (c->json) {
            fprintf(c->out, "%s", i ? ", " : "");
            json_string(c->out, v[i].name);
            if (isfinite(v[i].value) && integral(v[i].value))
                fprintf(c->out, ": %.0f", v[i].value);
            else
                fprintf(c->out, ": %s", num);
        } else {
            fprintf(c->out, "%s %s: %s%s%s", i ? "," : "", v[i].name, num, *v[i].unit ? " " : "",
                    v[i].unit);
        }
    }
    fputs(c->json ? "}}\n" : "\n", c->out);
    return true;
}

static void decode_line(const decode_ctx *c, char *line, size_t len, size_t lineno,
                        dbc_value *vals)
{
    while (len > 0 && (line[len - 1] == '\n' || line[len - 1] == '\r'))
        line[--len] = '\0';
    cd_line l;
    cd_status st = cd_parse_line_ex(line, len, CD_LENIENT_LENGTH, &l);
    if (st == CD_ESYNTAX)
        st = cd_parse_screen_line(line, len, &l);
    if (st == CD_SKIP) {
        if (!c->json)
            fprintf(c->out, "%s\n", line);
        return;
    }
    if (st != CD_OK) {
        if (c->json)
            json_error(c, NULL, "line %zu: not a candump frame", lineno);
        else
            fprintf(c->out, "%s\n", line);
        return;
    }
    if (l.frame.error || l.frame.rtr) {
        const char *why = l.frame.error ? "CAN error frame" : "remote request (no data)";
        if (c->json)
            json_error(c, &l, "%s", why);
        else
            fprintf(c->out, "%s :: %s\n", line, why);
        return;
    }
    if (c->obd && decode_obd(c, line, &l))
        return;
    decode_dbc(c, line, &l, vals);
}

static int usage_error(const char *why)
{
    fprintf(stderr, "evtelem decode: %s\nusage: evtelem decode --dbc FILE [--obd] [--json] "
                    "[--prune] [--single-line] LOG|-   (--help for details)\n",
            why);
    return 2;
}

/* fileio_lines' callback: one line of a log file (plain or .zst). */
static int decode_file_line(void *ctx, char *line, size_t len, long lineno)
{
    const decode_ctx *c = ctx;
    decode_line(c, line, len, (size_t)lineno, c->vals);
    return 0;
}

/* The frames of a session of an archive, as the lines they were read from. */
static int decode_archive(const decode_ctx *c, const char *db_path, int64_t session)
{
    sqlite3 *db;
    struct frames_reader *r;
    char err[640];
    size_t lineno = 0;
    int k;

    if (archive_open_ro(db_path, &db, err, sizeof(err)) != 0) {
        fprintf(stderr, "evtelem decode: %s\n", err);
        return 1;
    }
    if (frames_read_open(&r, db, session, INT64_MIN, INT64_MAX, NULL, 0, err, sizeof(err)) != 0) {
        fprintf(stderr, "evtelem decode: %s: %s\n", db_path, err);
        sqlite3_close(db);
        return 1;
    }
    {
        sqlite3_stmt *q;
        int found = 0;
        if (sqlite3_prepare_v2(db, "SELECT 1 FROM sessions WHERE id = ?", -1, &q, NULL) == SQLITE_OK) {
            sqlite3_bind_int64(q, 1, session);
            found = sqlite3_step(q) == SQLITE_ROW;
            sqlite3_finalize(q);
        }
        if (!found) {
            fprintf(stderr, "evtelem decode: %s: no session %lld in the archive\n", db_path,
                    (long long)session);
            frames_read_close(r);
            sqlite3_close(db);
            return 1;
        }
    }
    for (;;) {
        fb_frame fr;
        cd_line l;
        char line[256];
        int n;
        if ((k = frames_read_next(r, &fr, err, sizeof(err))) <= 0)
            break;
        fb_line(&fr, &l);
        if ((n = cd_format_line(&l, line, sizeof(line))) < 0)
            continue;
        decode_line(c, line, (size_t)n, ++lineno, c->vals);
    }
    if (k < 0)
        fprintf(stderr, "evtelem decode: %s: %s\n", db_path, err);
    frames_read_close(r);
    sqlite3_close(db);
    return k < 0;
}

int cmd_decode(int argc, char **argv)
{
    struct decode_args a = {0};
    const char *dbc_path, *log_path = NULL;
    decode_ctx c = {.out = stdout};
    int first, rc;

    if ((rc = opts_parse(&cmd_decode_opts, argc, argv, &a, &first)) != OPTS_GO_ON)
        return rc;
    if (argc - first > 1)
        return usage_error("only one LOG");
    if (first < argc)
        log_path = argv[first];
    if (a.db && (log_path || a.session < 1))
        return usage_error(log_path ? "a LOG or --db, not both" : "--db needs --session N");
    dbc_path = a.dbc;
    c.obd = a.obd;
    c.json = a.json;
    c.prune = a.prune;
    c.single = a.single;
    if (!log_path && !a.db)
        return usage_error("no LOG given (use - for standard input)");
    if (!dbc_path && !c.obd)
        return usage_error("--dbc FILE is required (or --obd)");

    dbc_db *db = NULL;
    if (dbc_path) {
        size_t n;
        char *text = slurp(dbc_path, &n);
        if (!text) {
            fprintf(stderr, "evtelem decode: %s: %s\n", dbc_path, strerror(errno));
            return 1;
        }
        dbc_error err;
        dbc_status st = dbc_load(text, n, dbc_path, &db, &err);
        free(text);
        if (st != DBC_OK) {
            fprintf(stderr, "evtelem decode: %s\n",
                    err.text[0] ? err.text : dbc_strerror(st));
            return 1;
        }
    }
    c.db = db;
    size_t nvals = dbc_max_signals(db);
    dbc_value *vals = calloc(nvals ? nvals : 1, sizeof *vals);
    c.order = calloc(nvals ? nvals : 1, sizeof *c.order);
    isotp_rx *rx = c.obd ? malloc(sizeof *rx) : NULL;
    rc = 0;
    if (!vals || !c.order || (c.obd && !rx)) {
        fprintf(stderr, "evtelem decode: out of memory\n");
        rc = 1;
    } else {
        if (rx)
            isotp_rx_init(rx, 0);
        c.rx = rx;
        c.vals = vals;
        if (a.db)
            rc = decode_archive(&c, a.db, a.session);
        else if (strcmp(log_path, "-") == 0) {
            char *line = NULL;
            size_t cap = 0, lineno = 0;
            ssize_t got;
            while ((got = getline(&line, &cap, stdin)) >= 0)
                decode_line(&c, line, (size_t)got, ++lineno, vals);
            if (ferror(stdin)) {
                fprintf(stderr, "evtelem decode: standard input: read error\n");
                rc = 1;
            }
            free(line);
        } else if (fileio_lines(log_path, decode_file_line, &c) < 0) {
            /* (a compressed log, LOG.zst, reads as its text) */
            fprintf(stderr, "evtelem decode: %s: %s\n", log_path, fileio_strerror(errno));
            rc = 1;
        }
    }
    if (fflush(stdout) != 0)
        rc = 1;
    free(rx);
    free(vals);
    free(c.order);
    dbc_free(db);
    return rc;
}

/* opts: each subcommand's options as one table (daemon/dconf.c's habit), read by the parser,
 * by --help's OPTIONS section and, through `evtelem --list-options`, by tests/man/check.sh. */
#ifndef EVTELEM_OPTS_H
#define EVTELEM_OPTS_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#define OPT_LIST_MAX 256

/* The values of a repeatable option, in the order given. */
struct opt_list {
    const char *v[OPT_LIST_MAX];
    int n;
};

enum opt_kind {
    OPTK_FLAG, /* no value: stores .set (1 when .set is 0) in an int */
    OPTK_STR,  /* any string, empty too: a const char * */
    OPTK_PATH, /* a file or folder name, not empty: a const char * */
    OPTK_INT,  /* a whole number from min to max, as strtoll reads it: an int64_t */
    OPTK_NUM,  /* a number from lo to hi, as strtod reads it: a double */
    OPTK_LIST, /* a string each time the option is given, at most max of them: a struct opt_list */
    OPTK_FN,   /* parsed and stored by fn; without a meta it takes no value (fn gets NULL) */
};

enum {
    OPTF_FINITE = 1,   /* OPTK_NUM: nan and inf refused (a bound at INFINITY alone lets inf in) */
    OPTF_ABOVE = 2,    /* OPTK_NUM: lo itself refused */
    OPTF_BELOW = 4,    /* OPTK_NUM: hi itself refused */
    OPTF_OPTIONAL = 8, /* OPTK_FN: a value only as --name=VALUE; without one fn gets NULL */
};

struct opt;
struct opt_cmd;

/* An OPTK_FN option: parses value for o into args (the command's struct). Returns 0, or -1
 * after saying why on stderr (opt_refuse says it the usual way). */
typedef int opt_fn(const struct opt_cmd *c, const struct opt *o, const char *value, void *args);

/* Appends to an option's help what is known only at run time (the presets), into buf. */
typedef void opt_more_fn(char *buf, size_t len);

/* One option. A table line gives the first members in order and the rest by name:
 *     {"grid-hz", 0, OPT_NUM(struct ingest_args, grid_hz), "HZ", "the alignment grid",
 *      .lo = 1, .hi = 100, .unit = "Hz", .def = "10"},
 * (the OPT_ macros end on a designator, so that "HZ" and the help fill meta and help). */
struct opt {
    const char *name;  /* the long name without "--"; NULL: only the letter */
    char letter;       /* the short option ('o' for -o), or 0 */
    enum opt_kind kind;
    opt_fn *fn;        /* OPTK_FN's parser */
    size_t off;        /* where the value goes in the command's struct */
    const char *meta;  /* the value in --help ("FILE"); NULL for a flag (it takes none) */
    const char *help;  /* --help's text for it, without the bounds and default (added) */
    double lo, hi;     /* OPTK_NUM's bounds (both always given: INFINITY for none) */
    int64_t min, max;  /* OPTK_INT's bounds; OPTK_LIST: at most max values (0: OPT_LIST_MAX) */
    int set;           /* OPTK_FLAG: the value stored (0: 1) */
    unsigned flags;    /* OPTF_* */
    const char *unit;  /* after the bounds in --help and in a refusal: "Hz" */
    const char *def;   /* the default as --help says it after "default ", NULL: nothing said */
    const char *why;   /* a refusal's reason instead of the bounds: "a session id (1, 2, ...)" */
    opt_more_fn *more; /* appends run-time text to help */
};

/* The member m of struct type T, checked at compile time to be a ctype. */
#define OPT_FIELD(T, m, ctype) _Generic(((T *)0)->m, ctype: offsetof(T, m))

#define OPT_FLAG(T, m) .kind = OPTK_FLAG, .off = OPT_FIELD(T, m, int)
#define OPT_STR(T, m) .kind = OPTK_STR, .off = OPT_FIELD(T, m, const char *)
#define OPT_PATH(T, m) .kind = OPTK_PATH, .off = OPT_FIELD(T, m, const char *)
#define OPT_INT(T, m) .kind = OPTK_INT, .off = OPT_FIELD(T, m, int64_t)
#define OPT_NUM(T, m) .kind = OPTK_NUM, .off = OPT_FIELD(T, m, double)
#define OPT_LIST(T, m) .kind = OPTK_LIST, .off = OPT_FIELD(T, m, struct opt_list)
#define OPT_FN(f) .kind = OPTK_FN, .fn = (f), .off = 0

/* A command's options and its --help around them. */
struct opt_cmd {
    const char *name;        /* "sim", "fit coastdown": messages begin "evtelem NAME: " */
    const struct opt *opts;
    size_t n;
    const char *head, *tail; /* --help before its OPTIONS section (ending in a blank line), after */
    void (*help)(FILE *f);   /* --help instead of head, OPTIONS and tail (fit: two tables) */
};

#define OPT_N(table) (sizeof(table) / sizeof((table)[0]))

/* opts_parse's "no exit status yet": the command goes on. */
#define OPTS_GO_ON (-1)

/* Parses argv[1..argc-1] (argv[0] is the command's name) into args by c's table, as
 * getopt_long would: --name=VALUE or --name VALUE, an unambiguous prefix of a name, -xVALUE or
 * -x VALUE, "--" ends the options, "-" alone is an argument. The arguments that are not
 * options are moved, in their order, to argv[*first..argc-1]. Returns OPTS_GO_ON; or 0 after
 * printing --help (-h) to stdout; or 2 after saying on stderr what is wrong (an unknown
 * option, a missing value, a value out of bounds: "evtelem export: --session 'x': a session
 * id (1, 2, ...)"). Example: {"export", "--db=a.db", "-o", "x.csv", "--ses", "2"} gives db
 * "a.db", -o "x.csv", session 2, *first 6. */
int opts_parse(const struct opt_cmd *c, int argc, char **argv, void *args, int *first);

/* Prints c's --help: head, "OPTIONS", one entry per option (the flag and metavar, the help
 * wrapped to 92 columns, the bounds with the unit and the default: "--grid-hz HZ  the
 * alignment grid (1 to 100 Hz; default 10)"), "-h, --help", a blank line, tail. */
void opts_help(FILE *f, const struct opt_cmd *c);

/* The option entries alone, each line indented by indent (4 in opts_help). */
void opts_print_options(FILE *f, const struct opt_cmd *c, int indent);

/* One line per option, "NAME --long" or "NAME -x" for one with only a letter: the list
 * tests/man/check.sh reads (`evtelem --list-options`). Example: "export -o". */
void opts_list(FILE *f, const struct opt_cmd *c);

/* Says "evtelem NAME: --OPT 'VALUE': why" on stderr; returns -1 (an opt_fn's refusal). */
int opt_refuse(const struct opt_cmd *c, const struct opt *o, const char *value,
               const char *why);

/* value as o's OPTK_INT would take it, into *x: 0, or -1 after opt_refuse with the bounds.
 * Example: "12" with min 1, max 100 gives 12; "0", "1e3", "" and "99999999999999999999"
 * are refused. For an opt_fn that keeps numbers in its own way (a list of session ids). */
int opt_int(const struct opt_cmd *c, const struct opt *o, const char *value, int64_t *x);

#endif

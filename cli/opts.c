/* opts: the subcommands' option tables parsed, listed and printed as --help (see opts.h). */
#include "opts.h"

#include <errno.h>
#include <inttypes.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#define HELP_WIDTH 92 /* columns of --help, as the texts around the options */
#define FLAG_WIDTH 24 /* a longer flag puts its help on the next line */
#define NBSP '\x01'  /* a space --help does not break a line at */

static const struct opt help_opt = {"help", 'h', .kind = OPTK_FLAG, .help = "this text"};

static void *field(void *args, const struct opt *o)
{
    return (char *)args + o->off;
}

static int takes_value(const struct opt *o)
{
    return o->kind != OPTK_FLAG && !(o->kind == OPTK_FN && !o->meta);
}

/* "--name" or "-x", as messages name the option. */
static const char *display(const struct opt *o, char *buf, size_t len)
{
    if (o->name)
        snprintf(buf, len, "--%s", o->name);
    else
        snprintf(buf, len, "-%c", o->letter);
    return buf;
}

static void number(char *buf, size_t len, double x)
{
    snprintf(buf, len, "%.15g", x);
}

/* The bounds in words with the unit: "from 1 to 100 Hz", "above 0, at most 10000"; with
 * from 0 a closed lower bound drops its "from" ("1 to 100 Hz", "1 or more"). Empty when
 * there are none. */
static void bounds_text(const struct opt *o, int from, char *buf, size_t len)
{
    char a[32], b[32];
    const char *f = from ? "from " : "";
    int above = (o->flags & OPTF_ABOVE) != 0, below = (o->flags & OPTF_BELOW) != 0;
    int lo_none, hi_none;

    if (o->kind == OPTK_INT) {
        snprintf(a, sizeof(a), "%" PRId64, o->min);
        snprintf(b, sizeof(b), "%" PRId64, o->max);
        lo_none = 0;
        hi_none = o->max == INT64_MAX;
        above = below = 0;
    } else if (o->kind == OPTK_NUM) {
        number(a, sizeof(a), o->lo);
        number(b, sizeof(b), o->hi);
        lo_none = isinf(o->lo) && o->lo < 0;
        hi_none = isinf(o->hi) && o->hi > 0;
    } else {
        buf[0] = '\0';
        return;
    }
    if (!lo_none && !hi_none && above)
        snprintf(buf, len, "above %s, %s %s", a, below ? "below" : "at most", b);
    else if (!lo_none && !hi_none)
        snprintf(buf, len, "%s%s to %s%s", f, a, below ? "below " : "", b);
    else if (!lo_none)
        snprintf(buf, len, above ? "above %s" : from ? "from %s up" : "%s or more", a);
    else if (!hi_none)
        snprintf(buf, len, below ? "below %s" : "at most %s", b);
    else
        buf[0] = '\0';
    if (buf[0] && o->unit) {
        size_t n = strlen(buf);
        snprintf(buf + n, len - n, " %s", o->unit);
    }
}

int opt_refuse(const struct opt_cmd *c, const struct opt *o, const char *value,
               const char *why)
{
    char name[64];
    fprintf(stderr, "evtelem %s: %s '%s': %s\n", c->name, display(o, name, sizeof(name)), value,
            why);
    return -1;
}

/* The reason a number is refused: o's why, else "a number from 1 to 100 Hz". */
static int refuse_number(const struct opt_cmd *c, const struct opt *o, const char *value)
{
    char b[96], why[128];
    if (o->why)
        return opt_refuse(c, o, value, o->why);
    bounds_text(o, 1, b, sizeof(b));
    snprintf(why, sizeof(why), "%s%s%s", o->kind == OPTK_INT ? "a whole number" : "a number",
             b[0] ? " " : "", b);
    return opt_refuse(c, o, value, why);
}

int opt_int(const struct opt_cmd *c, const struct opt *o, const char *value, int64_t *x)
{
    char *end;
    long long v;

    errno = 0;
    v = strtoll(value, &end, 10);
    if (end == value || *end || errno == ERANGE || v < o->min || v > o->max)
        return refuse_number(c, o, value);
    *x = (int64_t)v;
    return 0;
}

static int num(const struct opt_cmd *c, const struct opt *o, const char *value, double *x)
{
    char *end;
    double v = strtod(value, &end);
    unsigned fl = o->flags;

    /* each comparison is false for nan: nan is refused by the bounds whatever the flags */
    if (end == value || *end || ((fl & OPTF_FINITE) && !isfinite(v)) ||
        !((fl & OPTF_ABOVE) ? v > o->lo : v >= o->lo) ||
        !((fl & OPTF_BELOW) ? v < o->hi : v <= o->hi))
        return refuse_number(c, o, value);
    *x = v;
    return 0;
}

/* Stores value (NULL for an option without one) by o's kind. Returns 0 or -1 (said). */
static int take(const struct opt_cmd *c, const struct opt *o, const char *value, void *args)
{
    char name[64];

    if (o->kind == OPTK_FLAG) {
        *(int *)field(args, o) = o->set ? o->set : 1;
        return 0;
    }
    if (o->kind == OPTK_FN)
        return o->fn(c, o, value, args);
    if (!value) { /* only a table that gives OPTF_OPTIONAL to a kind other than OPTK_FN */
        fprintf(stderr, "evtelem %s: %s: no value\n", c->name, display(o, name, sizeof(name)));
        return -1;
    }
    switch (o->kind) {
    case OPTK_PATH:
        if (!*value)
            return opt_refuse(c, o, value, o->why ? o->why : "an empty name");
        /* fall through */
    case OPTK_STR:
        *(const char **)field(args, o) = value;
        return 0;
    case OPTK_INT:
        return opt_int(c, o, value, (int64_t *)field(args, o));
    case OPTK_NUM:
        return num(c, o, value, (double *)field(args, o));
    case OPTK_LIST: {
        struct opt_list *l = field(args, o);
        int max = o->max > 0 && o->max < OPT_LIST_MAX ? (int)o->max : OPT_LIST_MAX;
        if (l->n >= max) {
            fprintf(stderr, "evtelem %s: more than %d %s options\n", c->name, max,
                    display(o, name, sizeof(name)));
            return -1;
        }
        l->v[l->n++] = value;
        return 0;
    }
    default:
        return -1;
    }
}

/* A usage error in the options themselves: "evtelem CMD: ARG: what" and where to look. */
static int usage_error(const struct opt_cmd *c, const char *arg, const char *what)
{
    fprintf(stderr, "evtelem %s: %s: %s\nTry 'evtelem %s --help'.\n", c->name, arg, what,
            c->name);
    return 2;
}

static int missing(const struct opt_cmd *c, const struct opt *o)
{
    char name[64], typed[128];
    snprintf(typed, sizeof(typed), "%s %s", display(o, name, sizeof(name)), o->meta);
    return usage_error(c, typed, "the value is missing");
}

/* After o was recognised: its value, if it takes one (from "=VALUE" or the next argument). */
static int apply(const struct opt_cmd *c, const struct opt *o, const char *arg, const char *eq,
                 int argc, char **argv, int *i, void *args)
{
    const char *value = NULL;

    if (o == &help_opt) {
        if (eq)
            return usage_error(c, arg, "--help takes no value");
        if (c->help)
            c->help(stdout);
        else
            opts_help(stdout, c);
        return 0;
    }
    if (!takes_value(o) || (o->flags & OPTF_OPTIONAL)) {
        if (eq && !(o->flags & OPTF_OPTIONAL)) {
            char name[64], what[96];
            snprintf(what, sizeof(what), "%s takes no value", display(o, name, sizeof(name)));
            return usage_error(c, arg, what);
        }
        value = eq;
    } else if (eq) {
        value = eq;
    } else if (*i + 1 < argc) {
        value = argv[++*i];
    } else {
        return missing(c, o);
    }
    return take(c, o, value, args) == 0 ? OPTS_GO_ON : 2;
}

/* --name, --name=VALUE or an unambiguous prefix of a name. */
static int long_opt(const struct opt_cmd *c, int argc, char **argv, int *i, void *args)
{
    const char *arg = argv[*i], *name = arg + 2, *eq = strchr(name, '=');
    size_t n = eq ? (size_t)(eq - name) : strlen(name);
    const struct opt *hit = NULL;
    int prefixes = 0;
    char list[512] = "";

    for (size_t k = 0; k <= c->n && n > 0; k++) {
        const struct opt *o = k < c->n ? &c->opts[k] : &help_opt;
        if (!o->name || strncmp(o->name, name, n) != 0)
            continue;
        if (o->name[n] == '\0') { /* exact: wins over any prefix */
            hit = o;
            prefixes = 1;
            break;
        }
        hit = o;
        prefixes++;
        snprintf(list + strlen(list), sizeof(list) - strlen(list), "%s--%s",
                 prefixes > 1 ? ", " : "", o->name);
    }
    if (prefixes > 1) {
        char typed[128], what[600];
        snprintf(typed, sizeof(typed), "--%.*s", (int)n, name);
        snprintf(what, sizeof(what), "ambiguous: %s", list);
        return usage_error(c, typed, what);
    }
    if (!hit)
        return usage_error(c, arg, "unknown option");
    return apply(c, hit, arg, eq ? eq + 1 : NULL, argc, argv, i, args);
}

/* -x, -xVALUE, -x VALUE, and letters together ("-ho"). */
static int short_opts(const struct opt_cmd *c, int argc, char **argv, int *i, void *args)
{
    const char *arg = argv[*i];

    for (const char *p = arg + 1; *p; p++) {
        const struct opt *hit = *p == help_opt.letter ? &help_opt : NULL;
        char one[3] = {'-', *p, '\0'};
        int rc;
        for (size_t k = 0; k < c->n && !hit; k++)
            if (c->opts[k].letter && c->opts[k].letter == *p)
                hit = &c->opts[k];
        if (!hit)
            return usage_error(c, one, "unknown option");
        rc = apply(c, hit, one, takes_value(hit) && p[1] ? p + 1 : NULL, argc, argv, i, args);
        if (rc != OPTS_GO_ON || takes_value(hit))
            return rc;
    }
    return OPTS_GO_ON;
}

int opts_parse(const struct opt_cmd *c, int argc, char **argv, void *args, int *first)
{
    int npos = 0, i;

    for (i = 1; i < argc; i++) {
        char *a = argv[i];
        int rc;
        if (strcmp(a, "--") == 0) {
            i++;
            break;
        }
        if (a[0] != '-' || a[1] == '\0') {
            argv[1 + npos++] = a; /* (1 + npos <= i: a slot read already) */
            continue;
        }
        rc = a[1] == '-' ? long_opt(c, argc, argv, &i, args) : short_opts(c, argc, argv, &i, args);
        if (rc != OPTS_GO_ON)
            return rc;
    }
    for (; i < argc; i++)
        argv[1 + npos++] = argv[i];
    memmove(argv + argc - npos, argv + 1, (size_t)npos * sizeof(*argv));
    *first = argc - npos;
    return OPTS_GO_ON;
}

/* "-o, --output FILE", "--ha-discovery[=PREFIX]", "--json". */
static void flag_text(const struct opt *o, char *buf, size_t len)
{
    const char *meta = takes_value(o) && o->meta ? o->meta : "", *sp = meta[0] ? " " : "";

    if (o->flags & OPTF_OPTIONAL)
        snprintf(buf, len, "--%s[=%s]", o->name, meta);
    else if (o->letter && o->name)
        snprintf(buf, len, "-%c, --%s%s%s", o->letter, o->name, sp, meta);
    else if (o->name)
        snprintf(buf, len, "--%s%s%s", o->name, sp, meta);
    else
        snprintf(buf, len, "-%c%s%s", o->letter, sp, meta);
}

/* text from column at on, wrapped at HELP_WIDTH with continuation lines at column col. */
static void wrap(FILE *f, const char *text, int at, int col)
{
    const char *p = text;

    if (at > col - 2) {
        fputc('\n', f);
        at = 0;
    }
    fprintf(f, "%*s", col - at, "");
    at = col;
    while (*p) {
        size_t w = strcspn(p, " ");
        if (at > col && at + 1 + (int)w > HELP_WIDTH) {
            fprintf(f, "\n%*s", col, "");
            at = col;
        } else if (at > col) {
            fputc(' ', f);
            at++;
        }
        for (size_t k = 0; k < w; k++)
            fputc(p[k] == NBSP ? ' ' : p[k], f);
        at += (int)w;
        p += w;
        while (*p == ' ')
            p++;
    }
    fputc('\n', f);
}

/* The bounds and the default for --help, the bounds kept on one line (NBSP between their
 * words): "1 to 100 Hz; default 10". Empty when the table has neither. */
static void extras(const struct opt *o, char *buf, size_t len)
{
    bounds_text(o, 0, buf, len);
    for (char *p = buf; *p; p++)
        if (*p == ' ')
            *p = NBSP;
    if (o->def) {
        size_t n = strlen(buf);
        snprintf(buf + n, len - n, "%sdefault %s", n ? "; " : "", o->def);
    }
}

static void entry(FILE *f, const struct opt *o, int indent, int col)
{
    char flag[96], text[4096], x[160];
    size_t n;

    flag_text(o, flag, sizeof(flag));
    snprintf(text, sizeof(text), "%s", o->help ? o->help : "");
    n = strlen(text);
    if (o->more && n + 2 < sizeof(text)) {
        text[n++] = ' ';
        o->more(text + n, sizeof(text) - n);
        n = strlen(text);
    }
    extras(o, x, sizeof(x));
    if (x[0] && n > 0 && text[n - 1] == '.') /* a sentence: inside it */
        snprintf(text + n - 1, sizeof(text) - n + 1, " (%s).", x);
    else if (x[0])
        snprintf(text + n, sizeof(text) - n, "%s(%s)", n ? " " : "", x);
    fprintf(f, "%*s%s", indent, "", flag);
    wrap(f, text, indent + (int)strlen(flag), col);
}

void opts_print_options(FILE *f, const struct opt_cmd *c, int indent)
{
    int w = (int)strlen("-h, --help");
    char flag[96];

    for (size_t k = 0; k < c->n; k++) {
        int fw;
        flag_text(&c->opts[k], flag, sizeof(flag));
        fw = (int)strlen(flag);
        if (fw <= FLAG_WIDTH && fw > w)
            w = fw;
    }
    for (size_t k = 0; k < c->n; k++)
        entry(f, &c->opts[k], indent, indent + w + 2);
    entry(f, &help_opt, indent, indent + w + 2);
}

void opts_help(FILE *f, const struct opt_cmd *c)
{
    fputs(c->head, f);
    fputs("OPTIONS\n", f);
    opts_print_options(f, c, 4);
    if (c->tail[0]) {
        fputc('\n', f);
        fputs(c->tail, f);
    }
}

void opts_list(FILE *f, const struct opt_cmd *c)
{
    for (size_t k = 0; k < c->n; k++) {
        if (c->opts[k].name)
            fprintf(f, "%s --%s\n", c->name, c->opts[k].name);
        else
            fprintf(f, "%s -%c\n", c->name, c->opts[k].letter);
    }
}

/* evtelem: command line entry point; dispatches to the subcommands in commands.h. */
#include <stdio.h>
#include <string.h>

#include "commands.h"

static const struct {
    const char *name;
    int (*fn)(int, char **);
    const char *what;
} commands[] = {
    {"sim", cmd_sim, "simulate a vehicle over a drive cycle or route (the thesis's model)"},
    {"residual", cmd_residual, "find the effect the model lacks on a measured drive"},
    {"synth", cmd_synth, "write a synthetic measured drive with a hidden effect"},
    {"fit", cmd_fit, "calibrate coastdown (ch. 2) or battery (ch. 3) coefficients"},
    {"ingest", cmd_ingest, "run a recorded drive (bundle) through the pipeline into the archive"},
    {"sessions", cmd_sessions, "list the sessions of an archive"},
    {"export", cmd_export, "write a session as csv, xlsx, the thesis's comparison file, gpx, or its raw frames"},
    {"report", cmd_report, "write a session as one self-contained HTML report with the plots"},
    {"replay", cmd_replay, "play a recorded drive onto (v)can and ptys in real time"},
    {"decode", cmd_decode, "decode a candump log with a DBC file (or OBD-II)"},
    {"collect", cmd_collect, "store the fleet's MQTT stream in the central archive (PostgreSQL)"},
    {"push", cmd_push, "upload a car's archived sessions at full rate to the central archive"},
};

/* Every option table, for `evtelem --list-options` (tests/man/check.sh; not in --help). */
static const struct opt_cmd *const tables[] = {
    &cmd_sim_opts,
    &cmd_residual_opts,
    &cmd_synth_opts,
    &cmd_fit_coastdown_opts,
    &cmd_fit_battery_opts,
    &cmd_ingest_opts,
    &cmd_sessions_opts,
    &cmd_export_opts,
    &cmd_report_opts,
    &cmd_decode_opts,
    &cmd_collect_opts,
    &cmd_push_opts,
};

static void usage(FILE *f)
{
    fputs("usage: evtelem COMMAND [OPTIONS]\n\n"
          "evtelem: telemetry logger and vehicle model for electric vehicles.\n\n"
          "Commands:\n",
          f);
    for (size_t i = 0; i < sizeof(commands) / sizeof(commands[0]); i++)
        fprintf(f, "  %-8s %s\n", commands[i].name, commands[i].what);
    fputs("\n'evtelem COMMAND --help' describes each command.\n", f);
}

int main(int argc, char **argv)
{
    if (argc < 2) {
        usage(stderr);
        return 2;
    }
    if (strcmp(argv[1], "-h") == 0 || strcmp(argv[1], "--help") == 0 ||
        strcmp(argv[1], "help") == 0) {
        usage(stdout);
        return 0;
    }
    if (strcmp(argv[1], "--list-options") == 0) {
        for (size_t i = 0; i < sizeof(tables) / sizeof(tables[0]); i++)
            opts_list(stdout, tables[i]);
        return 0;
    }
    if (strcmp(argv[1], "--version") == 0) {
        puts("evtelem " EVTELEM_VERSION);
        return 0;
    }
    for (size_t i = 0; i < sizeof(commands) / sizeof(commands[0]); i++)
        if (strcmp(argv[1], commands[i].name) == 0)
            return commands[i].fn(argc - 1, argv + 1);
    fprintf(stderr, "evtelem: unknown command '%s'\n", argv[1]);
    usage(stderr);
    return 2;
}

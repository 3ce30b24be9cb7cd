/* commands: the evtelem subcommands. Each takes main's argc/argv from the subcommand's name on,
 * prints its own errors to stderr and returns the process exit status (0 ok, 1 failure,
 * 2 usage error). */
#ifndef EVTELEM_COMMANDS_H
#define EVTELEM_COMMANDS_H

#include "opts.h"
#include "replay.h" /* cmd_replay: the replayer lives in replay/ */

int cmd_sim(int argc, char **argv);
int cmd_decode(int argc, char **argv);
int cmd_residual(int argc, char **argv);
int cmd_synth(int argc, char **argv);
int cmd_fit(int argc, char **argv);
int cmd_ingest(int argc, char **argv);
int cmd_sessions(int argc, char **argv);
int cmd_export(int argc, char **argv);
int cmd_report(int argc, char **argv);
int cmd_collect(int argc, char **argv);
int cmd_push(int argc, char **argv);

/* Their option tables (cli/opts.h), for `evtelem --list-options` (tests/man/check.sh). */
extern const struct opt_cmd cmd_sim_opts;
extern const struct opt_cmd cmd_residual_opts;
extern const struct opt_cmd cmd_synth_opts;
extern const struct opt_cmd cmd_fit_coastdown_opts;
extern const struct opt_cmd cmd_fit_battery_opts;
extern const struct opt_cmd cmd_ingest_opts;
extern const struct opt_cmd cmd_sessions_opts;
extern const struct opt_cmd cmd_export_opts;
extern const struct opt_cmd cmd_report_opts;
extern const struct opt_cmd cmd_decode_opts;
extern const struct opt_cmd cmd_collect_opts;
extern const struct opt_cmd cmd_push_opts;

#endif

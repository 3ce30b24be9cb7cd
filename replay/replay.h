/* replay: `evtelem replay`, a recorded drive played onto (v)can and ptys in real time. Takes
 * main's argc/argv from "replay" on, prints its own errors to stderr and returns the exit
 * status (0 played, 1 failure, 2 usage), like the subcommands in cli/commands.h. */
#ifndef EVTELEM_REPLAY_H
#define EVTELEM_REPLAY_H

int cmd_replay(int argc, char **argv);

#endif

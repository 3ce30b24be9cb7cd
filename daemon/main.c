/* evtelem: command line entry point; dispatches to the subcommands in commands.h. */
#include <stdio.h>
#include <string.h>

#include "commands.h"

int main(int argc, char **argv)
{
    if (argc >= 2 && strcmp(argv[1], "sim") == 0)
        return cmd_sim(argc - 1, argv + 1);
    if (argc >= 2 && strcmp(argv[1], "decode") == 0)
        return cmd_decode(argc - 1, argv + 1);
    fprintf(stderr, "usage: evtelem sim|decode ...\n");
    return 2;
}

/* cmd_decode: `evtelem decode` (issue 3). Placeholder until the decoders land. */
#include <stdio.h>

#include "commands.h"

int cmd_decode(int argc, char **argv)
{
    (void)argc;
    (void)argv;
    fprintf(stderr, "evtelem decode: not built yet\n");
    return 1;
}

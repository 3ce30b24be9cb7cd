/* cmd_sim: placeholder */
#include "commands.h"
int cmd_sim(int argc, char **argv)
{
    (void)argc;
    (void)argv;
    return 1;
}

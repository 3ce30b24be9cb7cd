/* decoders: library-wide version string. */
#include "decoders.h"

const char *dec_version(void)
{
    return "1";
}

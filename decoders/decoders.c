/* decoders: placeholder translation unit until the decoders land (issue 3). */
#include "decoders.h"

const char *dec_version(void)
{
    return "0";
}

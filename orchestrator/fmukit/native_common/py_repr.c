/* Python's repr() of a float: see py_repr.h. */
#include "py_repr.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

const char *py_repr(double x, char *buf, size_t size)
{
    if (isnan(x))
        return "nan";
    if (isinf(x))
        return x > 0 ? "inf" : "-inf";
    int prec = 1;
    for (; prec < 17; prec++) { /* the fewest significant digits that round-trip */
        snprintf(buf, size, "%.*e", prec - 1, x);
        if (strtod(buf, NULL) == x)
            break;
    }
    snprintf(buf, size, "%.*e", prec - 1, x);
    int exponent = atoi(strchr(buf, 'e') + 1);
    if (exponent >= -4 && exponent < 16) { /* repr's fixed notation */
        int decimals = prec - 1 - exponent;
        snprintf(buf, size, "%.*f", decimals > 0 ? decimals : 0, x);
        if (!strchr(buf, '.') && strlen(buf) + 3 <= size)
            strcat(buf, ".0");
    }
    return buf;
}

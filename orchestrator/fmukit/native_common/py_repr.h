/* Python's repr() of a float, for the messages of both native FMUs (the cores' parameter
 * and input checks, the FMI layers) that read like the Python FMUs' word for word. */
#ifndef PHRI_PY_REPR_H
#define PHRI_PY_REPR_H

#include <stddef.h>

/* the shortest text that reads back as x, in repr's notation; buf or a literal */
const char *py_repr(double x, char *buf, size_t size);

#endif

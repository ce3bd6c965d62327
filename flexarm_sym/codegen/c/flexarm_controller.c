/* Hand-written (shipped in the flexarm_sym package): the plain controller API, double build
 * (see flexarm_controller.h).
 * Link with flexarm.c. */
#include "flexarm.h"

#define REAL double
#define CTX flexarm_ctrl
#define API(x) flexarm_ctrl_##x
#define GEN(x) flexarm_##x
#define COMPENSATED 0
#include "flexarm_controller_impl.h"

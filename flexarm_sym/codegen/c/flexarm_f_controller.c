/* Hand-written (shipped in the flexarm_sym package): the plain controller API, float build
 * (see flexarm_controller.h).
 * Link with flexarm_f.c. */
#include "flexarm_f.h"

#define REAL float
#define CTX flexarm_f_ctrl
#define API(x) flexarm_f_ctrl_##x
#define GEN(x) flexarm_f_##x
#define COMPENSATED 1
#include "flexarm_controller_impl.h"

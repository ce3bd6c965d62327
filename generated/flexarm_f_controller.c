/* Hand-written (not regenerated): the plain controller API, float build (see flexarm_controller.h).
 * Link with flexarm_f.c. */
#include "flexarm_f.h"

#define REAL float
#define CTX flexarm_f_ctrl
#define API(x) flexarm_f_ctrl_##x
#define GEN(x) flexarm_f_##x
#include "flexarm_controller_impl.h"

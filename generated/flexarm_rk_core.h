/* Hand-written (shipped in the flexarm_sym package): picks the integrator a loop runs, under one
 * set of names (rk_clip, rk_begin, rk_attempt, rk_next_h, rk_prepare_dense, rk_dense, RK_NK rows
 * of stages, k[RK_FSAL] the next step's k[0]):
 *
 *   FLEXARM_RK_DOP853 defined   Dormand-Prince 8(5,3), flexarm_dop853_core.h
 *   FLEXARM_RK_ADAMS defined    Adams-Bashforth-Moulton PECE, orders 1 .. 12, flexarm_adams_core.h
 *   otherwise                   Dormand-Prince 5(4),   flexarm_dp54_core.h (the default)
 *
 * A loop calls rk_begin(k) once, after k[0] = f(t0, y0) (the Adams method's history starts
 * there; nothing for a pair), and rk_next_h(err, h, h_max, &facold, &reject, k) with the stages
 * (the Adams method chose its step in rk_attempt, from its history; a pair ignores k).
 *
 * rk_dense_some(y, yn, k, h, th, o, idx, n, pk) writes only the components idx[0 .. n - 1] of
 * rk_dense's o (the same bits) from pk (an rk_packed, rk_dense_pack(yn, k, idx, n, pk) once a
 * step), and rk_dense_bound(yn, k, h) bounds max_i |o_i| over the step's
 * dense output (th in [0, 1 + 1e-12 / h]; not finite if some o_i may not be): the Adams method's
 * (the pairs: all of o, and no bound, INFINITY), for a caller that needs a few components of o at
 * many times in one step when the others are known to be within a limit.
 *
 * Define RK_N (the number of states) before including it. Callers: flexarm_rk_rollout.h (the
 * specialised build's flexarm_dp54.c, flexarm_dop853.c and flexarm_adams.c) and flexarm_mc.c
 * (into which flexarm_sym.simulation.c_backend pastes this file and the three cores). */
#ifndef FLEXARM_RK_CORE_H
#define FLEXARM_RK_CORE_H

#ifndef RK_N
#error "define RK_N (the number of states) before including flexarm_rk_core.h"
#endif

#ifdef FLEXARM_RK_DOP853
#define DOP853_N RK_N
#include "flexarm_dop853_core.h"
#define RK_NAME "DOP853"
#define RK_NK DOP853_NK
#define RK_FSAL DOP853_FSAL
#define rk_rhs_fn dop853_rhs_fn
#define rk_clip dop853_clip
#define rk_attempt dop853_attempt
#define rk_next_h dop853_next_h
#define rk_begin(k) ((void)(k))
#define rk_prepare_dense dop853_prepare_dense
#define rk_dense dop853_dense
#define rk_dense_some(y, yn, k, h, th, o, idx, n, pk) ((void)(idx), (void)(n), (void)(pk), dop853_dense(y, yn, k, h, th, o))
#define rk_dense_pack(yn, k, idx, n, pk) ((void)(yn), (void)(k), (void)(idx), (void)(n), (void)(pk))
typedef double rk_packed[1];
#define rk_dense_bound(yn, k, h) ((void)(yn), (void)(k), (void)(h), (double)INFINITY)
#elif defined(FLEXARM_RK_ADAMS)
#define ADAMS_N RK_N
#include "flexarm_adams_core.h"
#define RK_NAME "Adams"
#define RK_NK ADAMS_NK
#define RK_FSAL ADAMS_FSAL
#define rk_rhs_fn adams_rhs_fn
#define rk_clip adams_clip
#define rk_begin adams_begin
#define rk_attempt adams_attempt
#define rk_next_h adams_next_h
#define rk_prepare_dense adams_prepare_dense
#define rk_dense adams_dense
#define rk_dense_some adams_dense_some
#define rk_dense_pack adams_dense_pack
#define rk_packed adams_packed
#define rk_dense_bound adams_dense_bound
#else
#define DP54_N RK_N
#include "flexarm_dp54_core.h"
#define RK_NAME "DP54"
#define RK_NK DP54_NK
#define RK_FSAL DP54_FSAL
#define rk_rhs_fn dp54_rhs_fn
#define rk_clip dp54_clip
#define rk_attempt dp54_attempt
#define rk_next_h dp54_next_h
#define rk_begin(k) ((void)(k))
#define rk_prepare_dense dp54_prepare_dense
#define rk_dense dp54_dense
#define rk_dense_some(y, yn, k, h, th, o, idx, n, pk) ((void)(idx), (void)(n), (void)(pk), dp54_dense(y, yn, k, h, th, o))
#define rk_dense_pack(yn, k, idx, n, pk) ((void)(yn), (void)(k), (void)(idx), (void)(n), (void)(pk))
typedef double rk_packed[1];
#define rk_dense_bound(yn, k, h) ((void)(yn), (void)(k), (void)(h), (double)INFINITY)
#endif

#endif

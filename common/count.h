/* count.h: the flop and work counters of the counting build (make ... COUNT=1).
 *
 * Code is annotated by hand, as the paper did: FLOPS(ADD, 3) says "three
 * additions happen here". In a normal build every macro expands to nothing,
 * so the annotations cost no time. In a counting build the counts go to the
 * phase that is current (march, shade or setup), so that a lab can say
 * "square roots *in the march* fall by 90%". */
#ifndef COUNT_H
#define COUNT_H

#include <stdint.h>
#include <stdio.h>

enum flop_kind {
    ADD,   /* additions and subtractions */
    MUL,   /* multiplications */
    FMA,   /* fused multiply-adds (vector intrinsics, stage 6): two flops each */
    DIV,   /* divisions */
    SQRT,  /* square roots */
    CMP,   /* comparisons, min, max, clamp (per comparison) */
    OTHER, /* abs, negation of a sign, conversions */
    POW,   /* pow: 30 flops each in the total, as in the paper */
    TAN,   /* tan: 30 flops each */
    EXP,   /* exp: 30 flops each (the fog term) */
    FLOP_KINDS
};

enum work_kind {
    WORK_STEPS,       /* sphere-tracing steps, primary and shadow rays */
    WORK_EXACT,       /* exact distance evaluations of one object */
    WORK_BOUND,       /* enclosing-sphere (bound) evaluations of one object */
    WORK_MVM,         /* matrix-vector products (a point or a direction) */
    WORK_NORMALS,     /* normals computed */
    WORK_KINDS
};

enum count_phase { PHASE_SETUP, PHASE_MARCH, PHASE_SHADE, PHASES };

#ifdef COUNT_FLOPS
extern uint64_t count_flops[PHASES][FLOP_KINDS];
extern uint64_t count_work[WORK_KINDS];
#ifndef _OPENMP
extern int count_phase_now;
#define FLOPS(kind, n) (count_flops[count_phase_now][kind] += (uint64_t)(n))
#define WORK(kind, n) (count_work[kind] += (uint64_t)(n))
#else
/* A threaded stage (-fopenmp, stage 8): each thread has its phase, and the sums are
 * atomic, so a test may render on several threads. The renderer's counting build renders
 * on one (common/main.c), which attributes each count to the phase stage 7 does. */
extern _Thread_local int count_phase_now;
#define FLOPS(kind, n) \
    __atomic_fetch_add(&count_flops[count_phase_now][kind], (uint64_t)(n), __ATOMIC_RELAXED)
#define WORK(kind, n) __atomic_fetch_add(&count_work[kind], (uint64_t)(n), __ATOMIC_RELAXED)
#endif
#define COUNT_PHASE(ph) (count_phase_now = (ph))
#else
#define FLOPS(kind, n) ((void)0)
#define WORK(kind, n) ((void)0)
#define COUNT_PHASE(ph) ((void)0)
#endif

/* n multiply-adds written as a * b + c in C: a multiplication and an addition each.
 * The compiler never fuses them: -std=c11 turns contraction off (-ffp-contract=off)
 * and stages 1-5 are built without -mfma, so only stage 6's intrinsics
 * (_mm256_fmadd_ps) are fused multiply-adds, counted with FLOPS(FMA, n). */
#define FLOPS_MADD(n) (FLOPS(MUL, n), FLOPS(ADD, n))

/* Writes `, "flops": {...}, "work": {...}` (the tail of a JSON object) or
 * nothing when counting is off; returns 1 if it wrote something. */
int count_print_json(FILE *out);

#endif

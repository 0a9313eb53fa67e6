/* count.c: storage and JSON report of the counting build's counters. */
#include "count.h"

#ifdef COUNT_FLOPS
uint64_t count_flops[PHASES][FLOP_KINDS];
uint64_t count_work[WORK_KINDS];
#ifndef _OPENMP
int count_phase_now = PHASE_SETUP;
#else
_Thread_local int count_phase_now = PHASE_SETUP; /* count.h: a threaded stage's */
#endif

static const char *const flop_names[FLOP_KINDS] = {
    "add", "mul", "fma", "div", "sqrt", "cmp", "other", "pow", "tan", "exp"};
static const char *const work_names[WORK_KINDS] = {
    "steps", "exact_evals", "bound_evals", "mvm", "normals"};
static const char *const phase_names[PHASES] = {"setup", "march", "shade"};

/* The paper's weighting: an FMA is two flops, pow and tan about 30. */
static uint64_t flop_total(const uint64_t *c)
{
    uint64_t total = 0;
    for (int k = 0; k < FLOP_KINDS; k++) {
        uint64_t w = k == FMA ? 2 : (k == POW || k == TAN || k == EXP) ? 30 : 1;
        total += w * c[k];
    }
    return total;
}

int count_print_json(FILE *out)
{
    uint64_t all[FLOP_KINDS] = {0};
    fprintf(out, ", \"flops\": {");
    for (int ph = 0; ph < PHASES; ph++) {
        fprintf(out, "\"%s\": {", phase_names[ph]);
        for (int k = 0; k < FLOP_KINDS; k++) {
            all[k] += count_flops[ph][k];
            fprintf(out, "\"%s\": %llu, ", flop_names[k],
                    (unsigned long long)count_flops[ph][k]);
        }
        fprintf(out, "\"total\": %llu}, ", (unsigned long long)flop_total(count_flops[ph]));
    }
    for (int k = 0; k < FLOP_KINDS; k++)
        fprintf(out, "\"%s\": %llu, ", flop_names[k], (unsigned long long)all[k]);
    fprintf(out, "\"total\": %llu}, \"work\": {", (unsigned long long)flop_total(all));
    for (int k = 0; k < WORK_KINDS; k++)
        fprintf(out, "%s\"%s\": %llu", k ? ", " : "", work_names[k],
                (unsigned long long)count_work[k]);
    fprintf(out, "}");
    return 1;
}
#else
int count_print_json(FILE *out)
{
    (void)out;
    return 0;
}
#endif

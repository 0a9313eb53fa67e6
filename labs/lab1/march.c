/* march.c: the sphere-tracing loops. Every step asks every shape
 * for its exact distance, through scene_distance(). */
#include "march.h"
#include "params.h"

hit march_primary(const scene *s, ray r)
{
    real t = 0;
    int step = 0;
    while (step < MAX_STEPS && t < MAX_DISTANCE) {
        step++;
        int nearest;
        real d = scene_distance(s, v3_madd(r.origin, r.dir, t), &nearest);
        WORK(WORK_STEPS, 1);
        FLOPS(MUL, 1);
        FLOPS(CMP, 2);
        if (d <= HIT_THRESHOLD(t)) return (hit){nearest, t, step};
        t += d;
        FLOPS(ADD, 1);
    }
    return (hit){-1, MAX_DISTANCE, step};
}

real march_shadow(const scene *s, vec3 p, vec3 wi, real light_dist)
{
    real res = 1;
    real t = HIT_EPS;
    for (int step = 0; step < MAX_STEPS && t < light_dist; step++) {
        int nearest;
        real d = scene_distance(s, v3_madd(p, wi, t), &nearest);
        WORK(WORK_STEPS, 1);
        FLOPS(MUL, 2);
        FLOPS(CMP, 3);
        FLOPS(DIV, 1);
        FLOPS(ADD, 1);
        if (d <= HIT_THRESHOLD(t)) return 0;
        res = real_min(res, SHADOW_K * d / t);
        t += d;
    }
    return res;
}

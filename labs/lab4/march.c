/* march.c: the sphere-tracing loops. The nearest-shape search runs
 * kind by kind, so every distance call below is a direct, inlinable call,
 * and it takes a square root only when a shape becomes the nearest. */
#include "march.h"
#include "params.h"
#include "sdf.h"

/* Lowers *best to the nearest shape of one kind. `kind` is a constant at each
 * call site, so the switch in shape_closer() disappears after inlining. */
static inline void nearest_of_kind(const shape_list *l, shape_kind kind, vec3 p, real *best,
                                   int *nearest)
{
    for (int i = 0; i < l->count; i++) {
        const shape *sh = &l->items[i];
        // TODO(lab4): skip the exact distance when the enclosing sphere is no nearer than *best.
        WORK(WORK_EXACT, 1);
        if (shape_closer(kind, sh, to_object(sh, p), best)) *nearest = sh->id;
    }
}

real scene_distance(const scene *s, vec3 p, int *nearest)
{
    real best = INFINITY;
    *nearest = -1;
    nearest_of_kind(&s->of_kind[KIND_PLANE], KIND_PLANE, p, &best, nearest);
    nearest_of_kind(&s->of_kind[KIND_SPHERE], KIND_SPHERE, p, &best, nearest);
    nearest_of_kind(&s->of_kind[KIND_BOX], KIND_BOX, p, &best, nearest);
    nearest_of_kind(&s->of_kind[KIND_TORUS], KIND_TORUS, p, &best, nearest);
    nearest_of_kind(&s->of_kind[KIND_CONE], KIND_CONE, p, &best, nearest);
    nearest_of_kind(&s->of_kind[KIND_OCTAHEDRON], KIND_OCTAHEDRON, p, &best, nearest);
    return best;
}

hit march_primary(const scene *s, ray r)
{
    real t = 0;
    int step = 0;
    while (step < MAX_STEPS && t < MAX_DISTANCE) {
        step++;
        int nearest;
        // TODO(lab4): start the search from next_step_bound() of the step before (step_bound.h).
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

/* march.c: the sphere-tracing loops. The nearest-shape search runs
 * kind by kind, so every distance call below is a direct, inlinable call,
 * it takes a square root only when a shape becomes the nearest, and it skips
 * the exact distance of every shape whose enclosing sphere is too far,
 * starting from a bound that the previous step gives. */
#include "march.h"
#include "params.h"
#include "sdf.h"
#include "step_bound.h"

/* Lowers *best to the nearest shape of one kind. `kind` is a constant at each
 * call site, so the switch in shape_closer() disappears after inlining. */
static inline void nearest_of_kind(const shape_list *l, shape_kind kind, vec3 p_world,
                                   real *best, int *nearest)
{
    for (int i = 0; i < l->count; i++) {
        const shape *sh = &l->items[i];
#ifndef BOUND_BEFORE_TRANSFORM
        /* the paper's order: into object space, then the bound test */
        vec3 p = to_object(sh, p_world), centre_to_p = p;
#else /* a knob to measure the order: the test needs only p - position (lab 5's README) */
        vec3 centre_to_p = v3_sub(p_world, sh->position);
#endif
        if (kind != KIND_PLANE) {
            /* early termination: if even the enclosing sphere is no nearer than
             * *best, the shape cannot be, and its exact distance is not needed */
            real reach = *best + sh->bound_radius;
            real len2 = v3_length2(centre_to_p);
            WORK(WORK_BOUND, 1);
            FLOPS(ADD, 1);
            FLOPS(MUL, 1);
            FLOPS(CMP, 2);
            if (!(reach > 0) || !(len2 < reach * reach)) continue;
        }
#ifdef BOUND_BEFORE_TRANSFORM
        // TODO(lab5): this is a matrix-vector product per step and shape: move it out of the loop.
        vec3 p = to_object(sh, p_world);
#endif
        WORK(WORK_EXACT, 1);
        if (shape_closer(kind, sh, p, best)) *nearest = sh->id;
    }
}

/* The nearest shape at p, searching only the shapes nearer than `bound`, an
 * upper bound of the nearest distance (INFINITY: all of them). */
static real nearest_below(const scene *s, vec3 p, real bound, int *nearest)
{
    real best = bound; /* early termination starts from the bound */
    *nearest = -1;
    nearest_of_kind(&s->of_kind[KIND_PLANE], KIND_PLANE, p, &best, nearest);
    nearest_of_kind(&s->of_kind[KIND_SPHERE], KIND_SPHERE, p, &best, nearest);
    nearest_of_kind(&s->of_kind[KIND_BOX], KIND_BOX, p, &best, nearest);
    nearest_of_kind(&s->of_kind[KIND_TORUS], KIND_TORUS, p, &best, nearest);
    nearest_of_kind(&s->of_kind[KIND_CONE], KIND_CONE, p, &best, nearest);
    nearest_of_kind(&s->of_kind[KIND_OCTAHEDRON], KIND_OCTAHEDRON, p, &best, nearest);
    if (*nearest < 0 && bound < INFINITY) /* rounding beat the bound: search all */
        return nearest_below(s, p, INFINITY, nearest);
    return best;
}

real scene_distance(const scene *s, vec3 p, int *nearest)
{
    return nearest_below(s, p, INFINITY, nearest);
}

hit march_primary(const scene *s, ray r)
{
    real t = 0, bound = INFINITY;
    int step = 0;
    while (step < MAX_STEPS && t < MAX_DISTANCE) {
        step++;
        int nearest;
        real d = nearest_below(s, v3_madd(r.origin, r.dir, t), bound, &nearest);
        WORK(WORK_STEPS, 1);
        FLOPS(MUL, 2);
        FLOPS(CMP, 2);
        if (d <= HIT_THRESHOLD(t)) return (hit){nearest, t, step};
        t += d;
        bound = next_step_bound(d);
        FLOPS(ADD, 1);
    }
    return (hit){-1, MAX_DISTANCE, step};
}

real march_shadow(const scene *s, vec3 p, vec3 wi, real light_dist)
{
    real res = 1;
    real t = HIT_EPS, bound = INFINITY;
    for (int step = 0; step < MAX_STEPS && t < light_dist; step++) {
        int nearest;
        real d = nearest_below(s, v3_madd(p, wi, t), bound, &nearest);
        WORK(WORK_STEPS, 1);
        FLOPS(MUL, 3);
        FLOPS(CMP, 3);
        FLOPS(DIV, 1);
        FLOPS(ADD, 1);
        if (d <= HIT_THRESHOLD(t)) return 0;
        res = real_min(res, SHADOW_K * d / t);
        t += d;
        bound = next_step_bound(d);
    }
    return res;
}

/* march.c: the sphere-tracing loops. The nearest-shape search runs
 * kind by kind, so every distance call below is a direct, inlinable call,
 * it takes a square root only when a shape becomes the nearest, and it skips
 * the exact distance of every shape whose enclosing sphere is too far,
 * starting from a bound that the previous step gives. Rays are marched in each
 * shape's own space, transformed once per ray. */
#include <stdlib.h>

#include "march.h"
#include "params.h"
#include "sdf.h"
#include "step_bound.h"

int object_rays_init(object_rays *rays, const scene *s)
{
    for (int k = 0; k < KIND_COUNT; k++) {
        int n = s->of_kind[k].count;
        rays->of_kind[k] = calloc((size_t)(n ? n : 1), sizeof(local_ray));
        if (!rays->of_kind[k]) {
            object_rays_free(rays);
            return -1;
        }
    }
    return 0;
}

void object_rays_free(object_rays *rays)
{
    for (int k = 0; k < KIND_COUNT; k++) {
        free(rays->of_kind[k]);
        rays->of_kind[k] = NULL;
    }
}

void object_rays_set_origin(object_rays *rays, const scene *s, vec3 origin)
{
    for (int k = 0; k < KIND_COUNT; k++)
        for (int i = 0; i < s->of_kind[k].count; i++)
            rays->of_kind[k][i].origin = to_object(&s->of_kind[k].items[i], origin);
}

void object_rays_set_dir(object_rays *rays, const scene *s, vec3 dir)
{
    for (int k = 0; k < KIND_COUNT; k++) {
        for (int i = 0; i < s->of_kind[k].count; i++) {
            local_ray *r = &rays->of_kind[k][i];
            r->dir = mat3_apply(&s->of_kind[k].items[i].world_to_object, dir);
            r->closest_t = -v3_dot(r->origin, r->dir); /* dir has unit length */
            r->closest_dist2 = v3_length2(v3_madd(r->origin, r->dir, r->closest_t));
        }
    }
}

/* Lowers *best to the nearest shape of one kind at ray parameter t. `kind` is a
 * constant at each call site, so the switch in shape_closer() disappears. */
// TODO(lab6): process eight shapes per iteration, with the enclosing-sphere test and the
// TODO(lab6): ray transforms vectorised too.
static inline void nearest_of_kind(const shape_list *l, const local_ray *rays,
                                   shape_kind kind, real t, real *best, int *nearest)
{
    for (int i = 0; i < l->count; i++) {
        const shape *sh = &l->items[i];
        const local_ray *r = &rays[i];
        if (kind != KIND_PLANE) {
            /* early termination: if even the enclosing sphere is no nearer than
             * *best, the shape cannot be, and its exact distance is not needed */
            real reach = *best + sh->bound_radius, dt = t - r->closest_t;
            real len2 = r->closest_dist2 + dt * dt; /* squared distance from the centre */
            WORK(WORK_BOUND, 1);
            FLOPS(ADD, 2);
            FLOPS_MADD(1);
            FLOPS(MUL, 1);
            FLOPS(CMP, 2);
            if (!(reach > 0) || !(len2 < reach * reach)) continue;
        }
        WORK(WORK_EXACT, 1);
        vec3 p = v3_madd(r->origin, r->dir, t); /* object space */
        if (shape_closer(kind, sh, p, best)) *nearest = sh->id;
    }
}

/* The nearest shape at parameter t of the ray in `rays`, searching only the
 * shapes nearer than `bound`, an upper bound of the nearest distance. */
static real nearest_on_ray(const scene *s, const object_rays *rays, real t, real bound,
                           int *nearest)
{
    real best = bound; /* early termination starts from the bound */
    *nearest = -1;
    nearest_of_kind(&s->of_kind[KIND_PLANE], rays->of_kind[KIND_PLANE], KIND_PLANE, t, &best,
                    nearest);
    nearest_of_kind(&s->of_kind[KIND_SPHERE], rays->of_kind[KIND_SPHERE], KIND_SPHERE, t,
                    &best, nearest);
    nearest_of_kind(&s->of_kind[KIND_BOX], rays->of_kind[KIND_BOX], KIND_BOX, t, &best,
                    nearest);
    nearest_of_kind(&s->of_kind[KIND_TORUS], rays->of_kind[KIND_TORUS], KIND_TORUS, t, &best,
                    nearest);
    nearest_of_kind(&s->of_kind[KIND_CONE], rays->of_kind[KIND_CONE], KIND_CONE, t, &best,
                    nearest);
    nearest_of_kind(&s->of_kind[KIND_OCTAHEDRON], rays->of_kind[KIND_OCTAHEDRON],
                    KIND_OCTAHEDRON, t, &best, nearest);
    if (*nearest < 0 && bound < INFINITY) /* rounding beat the bound: search all */
        return nearest_on_ray(s, rays, t, INFINITY, nearest);
    return best;
}

/* For tests and tools: the march itself never asks for the distance at a world
 * point. Here the "ray" starts at p and is evaluated at t = 0. */
real scene_distance(const scene *s, vec3 p, int *nearest)
{
    object_rays rays;
    *nearest = -1;
    if (object_rays_init(&rays, s)) return INFINITY;
    object_rays_set_origin(&rays, s, p);
    object_rays_set_dir(&rays, s, v3(0, 0, 1)); /* any unit direction */
    real d = nearest_on_ray(s, &rays, 0, INFINITY, nearest);
    object_rays_free(&rays);
    return d;
}

hit march_primary(const scene *s, const object_rays *rays)
{
    real t = 0, bound = INFINITY;
    int step = 0;
    while (step < MAX_STEPS && t < MAX_DISTANCE) {
        step++;
        int nearest;
        real d = nearest_on_ray(s, rays, t, bound, &nearest);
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

real march_shadow(const scene *s, object_rays *rays, vec3 p, vec3 wi, real light_dist)
{
    object_rays_set_origin(rays, s, p);
    object_rays_set_dir(rays, s, wi);
    real res = 1;
    real t = HIT_EPS, bound = INFINITY;
    for (int step = 0; step < MAX_STEPS && t < light_dist; step++) {
        int nearest;
        real d = nearest_on_ray(s, rays, t, bound, &nearest);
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

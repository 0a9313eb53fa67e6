/* march.c: the sphere-tracing loops. The nearest-shape search runs
 * kind by kind, so every distance call below is a direct, inlinable call,
 * it takes a square root only when a shape becomes the nearest, and it skips
 * the exact distance of every shape whose enclosing sphere is too far. Rays are
 * marched in each shape's own space, transformed once per ray, and eight shapes
 * of a kind are processed at once with AVX2. */
#include <stdlib.h>

#include "march.h"
#include "params.h"
#include "sdf.h"
#include "sdf8.h"

int object_rays_init(object_rays *rays, const scene *s)
{
    for (int k = 0; k < KIND_COUNT; k++) {
        size_t n = (size_t)(s->lanes[k].padded ? s->lanes[k].padded : LANES);
        lane_rays *r = &rays->of_kind[k];
        r->storage = aligned_alloc(32, 8 * n * sizeof(float));
        if (!r->storage) {
            object_rays_free(rays);
            return -1;
        }
        for (int c = 0; c < 3; c++) {
            r->origin[c] = r->storage + c * n;
            r->dir[c] = r->storage + (3 + c) * n;
        }
        r->closest_t = r->storage + 6 * n;
        r->closest_dist2 = r->storage + 7 * n;
    }
    return 0;
}

void object_rays_free(object_rays *rays)
{
    for (int k = 0; k < KIND_COUNT; k++) {
        free(rays->of_kind[k].storage);
        rays->of_kind[k].storage = NULL;
    }
}

/* out = R * (v - shift) for eight shapes at once (R and shift per lane). */
static inline void rotate8(const shape_lanes *l, int i, f8 vx, f8 vy, f8 vz, float *out[3])
{
    const float *const *m = (const float *const *)l->rotation;
    for (int row = 0; row < 3; row++) {
        f8 r = _mm256_mul_ps(f8_load(m[3 * row] + i), vx);
        r = _mm256_fmadd_ps(f8_load(m[3 * row + 1] + i), vy, r);
        r = _mm256_fmadd_ps(f8_load(m[3 * row + 2] + i), vz, r);
        _mm256_store_ps(out[row] + i, r);
    }
    FLOPS8(MUL, 3);
    FLOPS8(FMA, 6);
    WORK(WORK_MVM, LANES);
}

void object_rays_set_origin(object_rays *rays, const scene *s, vec3 origin)
{
    for (int k = 0; k < KIND_COUNT; k++) {
        const shape_lanes *l = &s->lanes[k];
        for (int i = 0; i < l->padded; i += LANES) {
            f8 x = _mm256_sub_ps(f8_set(origin.x), f8_load(l->position[0] + i));
            f8 y = _mm256_sub_ps(f8_set(origin.y), f8_load(l->position[1] + i));
            f8 z = _mm256_sub_ps(f8_set(origin.z), f8_load(l->position[2] + i));
            FLOPS8(ADD, 3);
            rotate8(l, i, x, y, z, rays->of_kind[k].origin);
        }
    }
}

void object_rays_set_dir(object_rays *rays, const scene *s, vec3 dir)
{
    for (int k = 0; k < KIND_COUNT; k++) {
        const shape_lanes *l = &s->lanes[k];
        lane_rays *r = &rays->of_kind[k];
        for (int i = 0; i < l->padded; i += LANES) {
            rotate8(l, i, f8_set(dir.x), f8_set(dir.y), f8_set(dir.z), r->dir);
            f8 ox = f8_load(r->origin[0] + i), oy = f8_load(r->origin[1] + i);
            f8 oz = f8_load(r->origin[2] + i), dx = f8_load(r->dir[0] + i);
            f8 dy = f8_load(r->dir[1] + i), dz = f8_load(r->dir[2] + i);
            f8 dot = _mm256_fmadd_ps(oz, dz, _mm256_fmadd_ps(oy, dy, _mm256_mul_ps(ox, dx)));
            f8 tc = _mm256_sub_ps(_mm256_setzero_ps(), dot); /* dir has unit length */
            f8 d2 = f8_length2(_mm256_fmadd_ps(dx, tc, ox), _mm256_fmadd_ps(dy, tc, oy),
                               _mm256_fmadd_ps(dz, tc, oz));
            _mm256_store_ps(r->closest_t + i, tc);
            _mm256_store_ps(r->closest_dist2 + i, d2);
            FLOPS8(MUL, 1);
            FLOPS8(FMA, 5);
            FLOPS8(OTHER, 1);
        }
    }
}

/* The exact distances of shapes i .. i+7 of kind `kind` at object-space points. */
static inline f8 shape8_distance(shape_kind kind, const shape_lanes *l, int i, f8 x, f8 y, f8 z)
{
    f8 a = f8_load(l->param[0] + i), b = f8_load(l->param[1] + i);
    f8 c = f8_load(l->param[2] + i);
    switch (kind) {
    case KIND_PLANE: return sd8_plane(x, y, z, a, b, c, f8_load(l->param[3] + i));
    case KIND_SPHERE: return sd8_sphere(x, y, z, a);
    case KIND_BOX: return sd8_box(x, y, z, a, b, c);
    case KIND_TORUS: return sd8_torus(x, y, z, a, b);
    case KIND_CONE: return sd8_cone(x, y, z, a, b, c);
    default: return sd8_octahedron(x, y, z, a);
    }
}

/* The smallest of eight floats, in every lane. */
static inline f8 f8_min_all(f8 v)
{
    v = _mm256_min_ps(v, _mm256_permute2f128_ps(v, v, 1)); /* swap the 128-bit halves */
    v = _mm256_min_ps(v, _mm256_permute_ps(v, 0x4e));      /* swap pairs */
    return _mm256_min_ps(v, _mm256_permute_ps(v, 0xb1));   /* swap neighbours */
}

/* Lowers *best to the nearest shape of one kind at ray parameter t, eight
 * shapes per iteration. `kind` is a constant at each call site. */
static inline void nearest_of_kind(const shape_lanes *l, const lane_rays *r, shape_kind kind,
                                   float t, float *best, int *nearest)
{
    f8 vt = f8_set(t), zero = _mm256_setzero_ps();
    f8 vbest = f8_set(*best); /* the best so far, in every lane, kept in a register */
    int id = *nearest;
    for (int i = 0; i < l->padded; i += LANES) {
        /* early termination, lane by lane: a shape is a candidate only if its
         * enclosing sphere is nearer than the best; reach <= 0 never is */
        f8 dt = _mm256_sub_ps(vt, f8_load(r->closest_t + i));
        f8 len2 = _mm256_fmadd_ps(dt, dt, f8_load(r->closest_dist2 + i));
        f8 reach = _mm256_max_ps(_mm256_add_ps(vbest, f8_load(l->bound + i)), zero);
        f8 candidate = f8_lt(len2, _mm256_mul_ps(reach, reach));
        FLOPS8(FMA, 1);
        FLOPS8(ADD, 2);
        FLOPS8(MUL, 1);
        FLOPS8(CMP, 2);
        WORK(WORK_BOUND, LANES);
        if (!_mm256_movemask_ps(candidate)) continue;
        WORK(WORK_EXACT, LANES);
        /* the point at t in each shape's space */
        f8 x = _mm256_fmadd_ps(f8_load(r->dir[0] + i), vt, f8_load(r->origin[0] + i));
        f8 y = _mm256_fmadd_ps(f8_load(r->dir[1] + i), vt, f8_load(r->origin[1] + i));
        f8 z = _mm256_fmadd_ps(f8_load(r->dir[2] + i), vt, f8_load(r->origin[2] + i));
        FLOPS8(FMA, 3);
        f8 d = shape8_distance(kind, l, i, x, y, z);
        f8 closer = _mm256_and_ps(candidate, f8_lt(d, vbest));
        FLOPS8(CMP, 1);
        if (!_mm256_movemask_ps(closer)) continue;
        /* the nearest of the closer lanes; a tie goes to the lowest lane */
        f8 masked = f8_select(closer, d, f8_set(INFINITY));
        vbest = f8_min_all(masked);
        int lane = __builtin_ctz((unsigned)_mm256_movemask_ps(
            _mm256_cmp_ps(masked, vbest, _CMP_EQ_OQ)));
        FLOPS8(CMP, 4);
        id = l->id[i + lane];
    }
    *best = _mm256_cvtss_f32(vbest);
    *nearest = id;
}

/* The nearest shape at parameter t of the ray in `rays`. */
static real nearest_on_ray(const scene *s, const object_rays *rays, real t, int *nearest)
{
    real best = INFINITY;
    *nearest = -1;
    nearest_of_kind(&s->lanes[KIND_PLANE], &rays->of_kind[KIND_PLANE], KIND_PLANE, t, &best,
                    nearest);
    nearest_of_kind(&s->lanes[KIND_SPHERE], &rays->of_kind[KIND_SPHERE], KIND_SPHERE, t,
                    &best, nearest);
    nearest_of_kind(&s->lanes[KIND_BOX], &rays->of_kind[KIND_BOX], KIND_BOX, t, &best,
                    nearest);
    nearest_of_kind(&s->lanes[KIND_TORUS], &rays->of_kind[KIND_TORUS], KIND_TORUS, t, &best,
                    nearest);
    nearest_of_kind(&s->lanes[KIND_CONE], &rays->of_kind[KIND_CONE], KIND_CONE, t, &best,
                    nearest);
    nearest_of_kind(&s->lanes[KIND_OCTAHEDRON], &rays->of_kind[KIND_OCTAHEDRON],
                    KIND_OCTAHEDRON, t, &best, nearest);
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
    real d = nearest_on_ray(s, &rays, 0, nearest);
    object_rays_free(&rays);
    return d;
}

hit march_primary(const scene *s, const object_rays *rays)
{
    real t = 0;
    int step = 0;
    while (step < MAX_STEPS && t < MAX_DISTANCE) {
        step++;
        int nearest;
        real d = nearest_on_ray(s, rays, t, &nearest);
        WORK(WORK_STEPS, 1);
        FLOPS(MUL, 1);
        FLOPS(CMP, 2);
        if (d <= HIT_THRESHOLD(t)) return (hit){nearest, t, step};
        t += d;
        FLOPS(ADD, 1);
    }
    return (hit){-1, MAX_DISTANCE, step};
}

real march_shadow(const scene *s, object_rays *rays, vec3 p, vec3 wi, real light_dist)
{
    object_rays_set_origin(rays, s, p);
    object_rays_set_dir(rays, s, wi);
    real res = 1;
    real t = HIT_EPS;
    for (int step = 0; step < MAX_STEPS && t < light_dist; step++) {
        int nearest;
        real d = nearest_on_ray(s, rays, t, &nearest);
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

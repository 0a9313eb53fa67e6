/* march.c: the sphere-tracing loops. The nearest-shape search runs
 * kind by kind, so every distance call below is a direct, inlinable call,
 * it skips the exact distance of every shape whose enclosing sphere is too far,
 * starting from a bound that the previous step gives. Rays are marched in each
 * shape's own space, transformed once per ray, and eight shapes of a kind are
 * processed at once with AVX2. */
#include <float.h>
#include <stdint.h>
#include <stdlib.h>

#include "march.h"
#include "params.h"
#include "sdf8.h"
#include "step_bound.h"

int object_rays_init(object_rays *rays, const scene *s)
{
    for (int k = 0; k < KIND_COUNT; k++) {
        size_t n = (size_t)(s->lanes[k].blocks ? s->lanes[k].blocks : 1);
        rays->of_kind[k] = aligned_alloc(32, n * sizeof(ray_block));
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

/* out = R * v for the eight shapes of block b (R per lane). */
static inline void rotate8(const shape_block *b, f8 vx, f8 vy, f8 vz, float out[3][LANES])
{
    for (int row = 0; row < 3; row++) {
        f8 r = _mm256_mul_ps(f8_load(b->rotation[3 * row]), vx);
        r = _mm256_fmadd_ps(f8_load(b->rotation[3 * row + 1]), vy, r);
        r = _mm256_fmadd_ps(f8_load(b->rotation[3 * row + 2]), vz, r);
        _mm256_store_ps(out[row], r);
    }
    FLOPS8(MUL, 3);
    FLOPS8(FMA, 6);
    WORK(WORK_MVM, LANES);
}

void object_rays_set_origin(object_rays *rays, const scene *s, vec3 origin)
{
    for (int k = 0; k < KIND_COUNT; k++) {
        for (int j = 0; j < s->lanes[k].blocks; j++) {
            const shape_block *b = &s->lanes[k].block[j];
            f8 x = _mm256_sub_ps(f8_set(origin.x), f8_load(b->position[0]));
            f8 y = _mm256_sub_ps(f8_set(origin.y), f8_load(b->position[1]));
            f8 z = _mm256_sub_ps(f8_set(origin.z), f8_load(b->position[2]));
            FLOPS8(ADD, 3);
            rotate8(b, x, y, z, rays->of_kind[k][j].origin);
        }
    }
}

void object_rays_set_dir(object_rays *rays, const scene *s, vec3 dir)
{
    for (int k = 0; k < KIND_COUNT; k++) {
        for (int j = 0; j < s->lanes[k].blocks; j++) {
            const shape_block *b = &s->lanes[k].block[j];
            ray_block *r = &rays->of_kind[k][j];
            rotate8(b, f8_set(dir.x), f8_set(dir.y), f8_set(dir.z), r->dir);
            f8 ox = f8_load(r->origin[0]), oy = f8_load(r->origin[1]);
            f8 oz = f8_load(r->origin[2]), dx = f8_load(r->dir[0]);
            f8 dy = f8_load(r->dir[1]), dz = f8_load(r->dir[2]);
            f8 dot = _mm256_fmadd_ps(oz, dz, _mm256_fmadd_ps(oy, dy, _mm256_mul_ps(ox, dx)));
            f8 tc = _mm256_sub_ps(_mm256_setzero_ps(), dot); /* dir has unit length */
            f8 d2 = f8_length2(_mm256_fmadd_ps(dx, tc, ox), _mm256_fmadd_ps(dy, tc, oy),
                               _mm256_fmadd_ps(dz, tc, oz));
            f8 bound = f8_load(b->bound);
            _mm256_store_ps(r->closest_t, tc);
            _mm256_store_ps(r->gap2, _mm256_fnmadd_ps(bound, f8_abs(bound), d2));
            _mm256_store_ps(r->bound2, _mm256_add_ps(bound, bound));
            FLOPS8(MUL, 1);
            FLOPS8(FMA, 6);
            FLOPS8(ADD, 2);
            FLOPS8(OTHER, 1);
        }
    }
}

/* The exact distances of the eight shapes of block b, of kind `kind`, at
 * object-space points. */
static inline f8 shape8_distance(shape_kind kind, const shape_block *b, f8 x, f8 y, f8 z)
{
    f8 p0 = f8_load(b->param[0]), p1 = f8_load(b->param[1]), p2 = f8_load(b->param[2]);
    switch (kind) {
    case KIND_PLANE: return sd8_plane(x, y, z, p0, p1, p2, f8_load(b->param[3]));
    case KIND_SPHERE: return sd8_sphere(x, y, z, p0);
    case KIND_BOX: return sd8_box(x, y, z, p0, p1, p2);
    case KIND_TORUS: return sd8_torus(x, y, z, p0, p1);
    case KIND_CONE: return sd8_cone(x, y, z, p0, p1, p2);
    default: return sd8_octahedron(x, y, z, p0);
    }
}

/* The smallest of eight floats, in every lane. */
static inline f8 f8_min_all(f8 v)
{
    v = _mm256_min_ps(v, _mm256_permute2f128_ps(v, v, 1)); /* swap the 128-bit halves */
    v = _mm256_min_ps(v, _mm256_permute_ps(v, 0x4e));      /* swap pairs */
    return _mm256_min_ps(v, _mm256_permute_ps(v, 0xb1));   /* swap neighbours */
}

/* The search for the nearest shape at one t. Lane j holds the nearest of the
 * shapes seen in lane j of the blocks so far: one vector min per block, not a
 * horizontal one, links a block to the next, so blocks overlap in the core. */
typedef struct {
    f8 dist;     /* lane by lane: the nearest distance seen */
    __m256i key; /* and its shape_block.order (INT32_MAX for none) */
    f8 best;     /* the smallest of dist, in every lane */
    f8 p;        /* min(best, the step's bound), clamped to [FLT_MIN, FLT_MAX] so that
                  * p (2R + p) is never 0 * INF or INF - INF for a plane or a padding lane */
} search;

static inline void nearest_of_kind(const shape_lanes *l, const ray_block *rays,
                                   shape_kind kind, float t, search *q)
{
    f8 vt = f8_set(t);
    for (int j = 0; j < l->blocks; j++) {
        const ray_block *r = &rays[j];
        /* early termination, eight lanes at once: the squared distance to the
         * centre less (p + bound)^2 is negative (its sign bit set) exactly when
         * the enclosing sphere is nearer than p */
        f8 dt = _mm256_sub_ps(vt, f8_load(r->closest_t));
        f8 e = _mm256_fmadd_ps(dt, dt, f8_load(r->gap2));
        e = _mm256_fnmadd_ps(q->p, _mm256_add_ps(f8_load(r->bound2), q->p), e);
        FLOPS8(FMA, 2);
        FLOPS8(ADD, 2);
        WORK(WORK_BOUND, LANES);
        if (_mm256_testz_ps(e, e)) continue; /* no sign bit: no candidate */
        WORK(WORK_EXACT, LANES);
        const shape_block *b = &l->block[j];
        /* the point at t in each shape's space */
        f8 x = _mm256_fmadd_ps(f8_load(r->dir[0]), vt, f8_load(r->origin[0]));
        f8 y = _mm256_fmadd_ps(f8_load(r->dir[1]), vt, f8_load(r->origin[1]));
        f8 z = _mm256_fmadd_ps(f8_load(r->dir[2]), vt, f8_load(r->origin[2]));
        FLOPS8(FMA, 3);
        /* all eight lanes are exact; padding lanes (bound2's sign bit) are +INF */
        f8 d = _mm256_blendv_ps(shape8_distance(kind, b, x, y, z), f8_set(INFINITY),
                                f8_load(r->bound2));
        __m256i key = _mm256_load_si256((const __m256i *)b->order);
        /* nearer, or as near and first in the search order (ties: lower index) */
        f8 tie = _mm256_and_ps(_mm256_cmp_ps(d, q->dist, _CMP_EQ_OQ),
                               _mm256_castsi256_ps(_mm256_cmpgt_epi32(q->key, key)));
        f8 closer = _mm256_or_ps(f8_lt(d, q->dist), tie);
        q->dist = _mm256_min_ps(d, q->dist);
        q->key = _mm256_castps_si256(f8_select(closer, _mm256_castsi256_ps(key),
                                               _mm256_castsi256_ps(q->key)));
        /* the bound for the blocks still to come; nothing waits on it but the
         * branch above, which the core predicts */
        q->best = f8_min_all(q->dist);
        q->p = _mm256_min_ps(_mm256_max_ps(q->best, f8_set(FLT_MIN)), q->p);
        FLOPS8(CMP, 8);
    }
}

/* The nearest shape at parameter t of the ray in `rays`, searching only the
 * shapes nearer than `bound`, an upper bound of the nearest distance. */
// TODO(lab7): search the list of the slice the ray's t is in, one shape at a time for
// TODO(lab7): all eight rays, with the same bound test and the same nearest distance
static real nearest_on_ray(const scene *s, const object_rays *rays, real t, real bound,
                           int *nearest)
{
    float p = bound < FLT_MAX ? (bound > FLT_MIN ? bound : FLT_MIN) : FLT_MAX;
    search q = {f8_set(INFINITY), _mm256_set1_epi32(INT32_MAX), f8_set(INFINITY), f8_set(p)};
    nearest_of_kind(&s->lanes[KIND_PLANE], rays->of_kind[KIND_PLANE], KIND_PLANE, t, &q);
    nearest_of_kind(&s->lanes[KIND_SPHERE], rays->of_kind[KIND_SPHERE], KIND_SPHERE, t, &q);
    nearest_of_kind(&s->lanes[KIND_BOX], rays->of_kind[KIND_BOX], KIND_BOX, t, &q);
    nearest_of_kind(&s->lanes[KIND_TORUS], rays->of_kind[KIND_TORUS], KIND_TORUS, t, &q);
    nearest_of_kind(&s->lanes[KIND_CONE], rays->of_kind[KIND_CONE], KIND_CONE, t, &q);
    nearest_of_kind(&s->lanes[KIND_OCTAHEDRON], rays->of_kind[KIND_OCTAHEDRON],
                    KIND_OCTAHEDRON, t, &q);
    real best = _mm256_cvtss_f32(q.best);
    if (bound < INFINITY && !(best < bound)) /* rounding beat the bound: search all */
        return nearest_on_ray(s, rays, t, INFINITY, nearest);
    /* of the lanes at the minimum, the shape first in the search order */
    __m256i tied = _mm256_castps_si256(_mm256_cmp_ps(q.dist, q.best, _CMP_EQ_OQ));
    __m256i key = _mm256_blendv_epi8(_mm256_set1_epi32(INT32_MAX), q.key, tied);
    __m128i k4 = _mm_min_epi32(_mm256_castsi256_si128(key), _mm256_extracti128_si256(key, 1));
    k4 = _mm_min_epi32(k4, _mm_shuffle_epi32(k4, 0x4e));
    k4 = _mm_min_epi32(k4, _mm_shuffle_epi32(k4, 0xb1));
    int order = _mm_cvtsi128_si32(k4);
    *nearest = order == INT32_MAX || !(best < INFINITY)
                   ? -1 : s->of_kind[order >> 24].items[order & 0xffffff].id;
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

// TODO(lab7): a ray is done (a miss) once past the reach of its tile's last candidate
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

// TODO(lab7): a shadow ray is done once past its last candidate's reach (t / SHADOW_K)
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

/* march.c: the sphere-tracing loops, eight rays at a time. A step searches the list of
 * the slice its ray is in, as stage 6 searches every shape: a shape whose enclosing
 * sphere is too far is skipped, the rest are evaluated exactly, one shape at a time in
 * the search order, each for the eight rays at once with AVX2. So no shape is padded,
 * and a ray that can need two shapes searches two. A ray stops where it is done. */
#include <float.h>
#include <stdint.h>
#include <stdlib.h>

#include "march.h"
#include "sdf.h"
#include "sdf8.h"
#include "step_bound.h"

#define SLACK 1e-5f /* relative slack of the reach of each ray, above float rounding */

int packet_init(packet *pk, const scene *s)
{
    int n = 0;
    for (int k = 0; k < KIND_COUNT; k++) n += s->of_kind[k].count;
    size_t room = (size_t)(n ? n : 1);
    *pk = (packet){.rays = aligned_alloc(32, room * sizeof(shape_rays)),
                   .made = calloc(room, sizeof(unsigned))};
    if (!pk->rays || !pk->made) {
        packet_free(pk);
        return -1;
    }
    return 0;
}

void packet_free(packet *pk)
{
    free(pk->rays);
    free(pk->made);
    pk->rays = NULL, pk->made = NULL;
}

static inline f8 lane_mask(int lanes)
{
    __m256i bit = _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128);
    __m256i set = _mm256_and_si256(_mm256_set1_epi32(lanes), bit);
    return _mm256_castsi256_ps(_mm256_cmpeq_epi32(set, bit));
}

/* out = m * v for one matrix and eight vectors */
static inline void rotate8(const mat3 *m, f8 vx, f8 vy, f8 vz, float out[3][LANES])
{
    for (int row = 0; row < 3; row++) {
        f8 r = _mm256_mul_ps(f8_set(m->m[row][0]), vx);
        r = _mm256_fmadd_ps(f8_set(m->m[row][1]), vy, r);
        r = _mm256_fmadd_ps(f8_set(m->m[row][2]), vz, r);
        _mm256_store_ps(out[row], r);
    }
    FLOPS8(MUL, 3);
    FLOPS8(FMA, 6);
    WORK(WORK_MVM, LANES);
}

/* Where each ray passes the centre of the shape's space closest, t_c, and the squared
 * distance there (a sum of squares, without cancellation). */
static inline void closest_approach(const shape_rays *r, f8 *tc, f8 *d2)
{
    f8 ox = f8_load(r->origin[0]), oy = f8_load(r->origin[1]), oz = f8_load(r->origin[2]);
    f8 dx = f8_load(r->dir[0]), dy = f8_load(r->dir[1]), dz = f8_load(r->dir[2]);
    f8 dot = _mm256_fmadd_ps(oz, dz, _mm256_fmadd_ps(oy, dy, _mm256_mul_ps(ox, dx)));
    *tc = _mm256_sub_ps(_mm256_setzero_ps(), dot); /* dir has unit length */
    *d2 = f8_length2(_mm256_fmadd_ps(dx, *tc, ox), _mm256_fmadd_ps(dy, *tc, oy),
                     _mm256_fmadd_ps(dz, *tc, oz));
    FLOPS8(MUL, 1);
    FLOPS8(FMA, 5);
    FLOPS8(ADD, 1);
}

/* The end of the part of each ray within reach of the sphere of radius R about the
 * origin of the shape's space, -INF where there is none: |o + t d| <= R + a + b t, a
 * quadratic in w = t - t_c about the closest approach: (1 - b^2) w^2 - 2 rho b w + d2 -
 * rho^2 <= 0, rho the reach-padded radius at t_c. Its start goes to *enter. */
static f8 sphere_reach8(const shape_rays *r, real radius, reach rc, f8 *enter)
{
    f8 tc, d2;
    closest_approach(r, &tc, &d2);
    f8 r0 = f8_set(radius + rc.a + SLACK * (1 + radius)), b = f8_set(rc.b);
    f8 rho = _mm256_fmadd_ps(f8_set(SLACK), f8_abs(tc), _mm256_fmadd_ps(b, tc, r0));
    f8 disc = _mm256_fnmadd_ps(f8_set(1 - rc.b * rc.b), d2, _mm256_mul_ps(rho, rho));
    f8 root = _mm256_sqrt_ps(_mm256_max_ps(disc, _mm256_setzero_ps()));
    f8 inv = f8_set(1 / (1 - rc.b * rc.b));
    f8 mid = _mm256_fmadd_ps(_mm256_mul_ps(rho, b), inv, tc);
    f8 none = _mm256_or_ps(f8_lt(disc, _mm256_setzero_ps()), f8_lt(rho, _mm256_setzero_ps()));
    *enter = f8_select(none, f8_set(INFINITY), _mm256_fnmadd_ps(root, inv, mid));
    FLOPS8(MUL, 3);
    FLOPS8(FMA, 6);
    FLOPS8(SQRT, 1);
    FLOPS8(CMP, 3);
    FLOPS8(OTHER, 3);
    return f8_select(none, f8_set(-INFINITY), _mm256_fmadd_ps(root, inv, mid));
}

/* The same for a plane (world space): h(t) = h0 + t n.d <= a + b t, one linear
 * inequality; the part is [crossing, inf) when the ray closes in faster than the reach
 * grows, (-inf, crossing] otherwise. */
static f8 plane_reach8(const shape_rays *out, const shape *sh, reach rc, f8 *enter)
{
    vec3 n = sh->params.plane.normal;
    f8 nx = f8_set(n.x), ny = f8_set(n.y), nz = f8_set(n.z);
    f8 ox = f8_load(out->origin[0]), oy = f8_load(out->origin[1]);
    f8 oz = f8_load(out->origin[2]);
    f8 h0 = sd8_plane(ox, oy, oz, nx, ny, nz, f8_set(sh->params.plane.displacement));
    f8 nd = _mm256_fmadd_ps(nz, f8_load(out->dir[2]), _mm256_fmadd_ps(
        ny, f8_load(out->dir[1]), _mm256_mul_ps(nx, f8_load(out->dir[0]))));
    /* rounding of h grows with |p| <= |o| + t: a slack a' + b' t */
    f8 size = _mm256_add_ps(_mm256_add_ps(f8_abs(ox), f8_abs(oy)), f8_abs(oz));
    f8 a = _mm256_fmadd_ps(f8_set(SLACK), size, f8_set(rc.a + SLACK * (1 + fabs(
        sh->params.plane.displacement))));
    f8 g0 = _mm256_sub_ps(h0, a), g1 = _mm256_sub_ps(nd, f8_set(rc.b + SLACK));
    f8 crossing = _mm256_div_ps(_mm256_sub_ps(_mm256_setzero_ps(), g0), g1);
    f8 closing = f8_lt(g1, _mm256_setzero_ps());
    *enter = f8_select(closing, crossing, f8_set(-INFINITY));
    FLOPS8(MUL, 1);
    FLOPS8(FMA, 3);
    FLOPS8(ADD, 5);
    FLOPS8(DIV, 1);
    FLOPS8(CMP, 1);
    FLOPS8(OTHER, 3);
    return f8_select(closing, f8_set(INFINITY), crossing);
}

/* The packet's rays in the space of tile shape u: R^T (o - position), R^T d, and their
 * closest approach to its centre. */
static inline void make_rays(packet *pk, int u)
{
    const shape *sh = pk->tile->shape[u];
    const ray8 *r = pk->r;
    shape_rays *out = &pk->rays[u];
    rotate8(&sh->world_to_object, _mm256_sub_ps(f8_load(r->origin[0]), f8_set(
                sh->position.x)), _mm256_sub_ps(f8_load(r->origin[1]), f8_set(
                sh->position.y)), _mm256_sub_ps(f8_load(r->origin[2]), f8_set(
                sh->position.z)), out->origin);
    rotate8(&sh->world_to_object, f8_load(r->dir[0]), f8_load(r->dir[1]), f8_load(r->dir[2]),
            out->dir);
    f8 tc, d2;
    closest_approach(out, &tc, &d2);
    _mm256_store_ps(out->closest_t, tc);
    _mm256_store_ps(out->gap2, _mm256_sub_ps(d2, f8_set(sh->bound_radius *
                                                        sh->bound_radius)));
    pk->made[u] = pk->serial;
    FLOPS8(ADD, 4);
}

void packet_prepare(packet *pk, const tile_shapes *tile, const ray8 *r, reach rc)
{
    pk->tile = tile, pk->r = r;
    if (++pk->serial == 0) { /* wrapped: no stale mark may match */
        for (int u = 0; u < tile->count; u++) pk->made[u] = 0;
        pk->serial = 1;
    }
    f8 t_min = f8_load(r->t_min), t_max = f8_load(r->t_max), lanes = lane_mask(r->lanes);
    f8 done = f8_set(-INFINITY);
    for (int e = 0; e < tile->reaches; e++) {
        int u = tile->reach[e];
        const shape *sh = tile->shape[u];
        make_rays(pk, u);
        WORK(WORK_BOUND, LANES);
        f8 enter, leave = sh->bound_radius == INFINITY /* a plane */
                              ? plane_reach8(&pk->rays[u], sh, rc, &enter)
                              : sphere_reach8(&pk->rays[u], sh->bound_radius, rc, &enter);
        /* the part of the ray within reach, clipped to [t_min, t_max) */
        f8 some = _mm256_and_ps(f8_lt(_mm256_max_ps(enter, t_min),
                                      _mm256_min_ps(leave, t_max)), lanes);
        done = _mm256_max_ps(done, f8_select(some, leave, f8_set(-INFINITY)));
        FLOPS8(CMP, 4);
    }
    /* the slices end where the tile's rays are done */
    _mm256_store_ps(pk->done, _mm256_min_ps(done, f8_set(tile->slices * tile->slice)));
}

/* The exact distances of one shape of kind `kind` at eight object-space points. */
static inline f8 shape8_distance(shape_kind kind, const shape *sh, f8 x, f8 y, f8 z)
{
    const shape_params *a = &sh->params;
    switch (kind) {
    case KIND_PLANE:
        return sd8_plane(x, y, z, f8_set(a->plane.normal.x), f8_set(a->plane.normal.y),
                         f8_set(a->plane.normal.z), f8_set(a->plane.displacement));
    case KIND_SPHERE: return sd8_sphere(x, y, z, f8_set(a->sphere.radius));
    case KIND_BOX:
        return sd8_box(x, y, z, f8_set(a->box.extents.x), f8_set(a->box.extents.y),
                       f8_set(a->box.extents.z));
    case KIND_TORUS: return sd8_torus(x, y, z, f8_set(a->torus.r1), f8_set(a->torus.r2));
    case KIND_CONE:
        return sd8_cone(x, y, z, f8_set(a->cone.r1), f8_set(a->cone.r2), f8_set(a->cone.h));
    default: return sd8_octahedron(x, y, z, f8_set(a->octahedron.s));
    }
}

/* The search for the nearest shape at one t of each ray, lane by lane. */
typedef struct {
    f8 dist;    /* the nearest distance seen */
    __m256i id; /* and its file index, -1 for none */
    f8 p;       /* min(dist, the step's bound), clamped to [FLT_MIN, FLT_MAX] so that
                 * p (2R + p) is never 0 * INF */
} search8;

/* The search of slice i's list of kind `kind` for the rays in `lanes`. */
static inline search8 nearest_of_kind(shape_kind kind, packet *pk, int i, f8 t, f8 lanes,
                                      search8 q)
{
    const tile_shapes *tile = pk->tile;
    for (int e = tile->first[i * KIND_COUNT + kind]; e < tile->first[i * KIND_COUNT + kind + 1];
         e++) {
        int u = tile->index[e];
        const shape *sh = tile->shape[u];
        if (pk->made[u] != pk->serial) make_rays(pk, u);
        const shape_rays *r = &pk->rays[u];
        if (kind != KIND_PLANE) {
            /* the enclosing sphere nearer than p: (t - t_c)^2 + gap2 - p (2R + p) < 0 */
            f8 dt = _mm256_sub_ps(t, f8_load(r->closest_t));
            f8 e2 = _mm256_fmadd_ps(dt, dt, f8_load(r->gap2));
            e2 = _mm256_fnmadd_ps(q.p, _mm256_add_ps(f8_set(2 * sh->bound_radius), q.p), e2);
            e2 = _mm256_and_ps(e2, lanes);
            FLOPS8(FMA, 2);
            FLOPS8(ADD, 2);
            WORK(WORK_BOUND, LANES);
            if (_mm256_testz_ps(e2, e2)) continue; /* no sign bit: no ray needs it */
        }
        WORK(WORK_EXACT, LANES);
        f8 x = _mm256_fmadd_ps(f8_load(r->dir[0]), t, f8_load(r->origin[0]));
        f8 y = _mm256_fmadd_ps(f8_load(r->dir[1]), t, f8_load(r->origin[1]));
        f8 z = _mm256_fmadd_ps(f8_load(r->dir[2]), t, f8_load(r->origin[2]));
        FLOPS8(FMA, 3);
        f8 d = shape8_distance(kind, sh, x, y, z);
        /* strictly nearer: a tie goes to the shape first in the search order */
        f8 closer = f8_lt(d, q.dist);
        q.dist = _mm256_min_ps(d, q.dist);
        q.id = _mm256_castps_si256(f8_select(closer, _mm256_castsi256_ps(
            _mm256_set1_epi32(sh->id)), _mm256_castsi256_ps(q.id)));
        q.p = _mm256_min_ps(_mm256_max_ps(q.dist, f8_set(FLT_MIN)), q.p);
        FLOPS8(CMP, 4);
    }
    return q;
}

static inline search8 nearest_in_slice(packet *pk, int i, f8 t, f8 bound, f8 lanes, search8 q)
{
    q.p = _mm256_min_ps(_mm256_max_ps(bound, f8_set(FLT_MIN)), f8_set(FLT_MAX));
    q = nearest_of_kind(KIND_PLANE, pk, i, t, lanes, q);
    q = nearest_of_kind(KIND_SPHERE, pk, i, t, lanes, q);
    q = nearest_of_kind(KIND_BOX, pk, i, t, lanes, q);
    q = nearest_of_kind(KIND_TORUS, pk, i, t, lanes, q);
    q = nearest_of_kind(KIND_CONE, pk, i, t, lanes, q);
    return nearest_of_kind(KIND_OCTAHEDRON, pk, i, t, lanes, q);
}

/* The nearest shape at t of each active ray: the rays of one slice at a time, each
 * searching that slice's list, whose nearest is the scene's. */
static search8 nearest8(packet *pk, f8 t, f8 bound, f8 active)
{
    search8 q = {f8_set(INFINITY), _mm256_set1_epi32(-1), f8_set(FLT_MAX)};
    __m256i slice = _mm256_min_epi32(_mm256_max_epi32(_mm256_cvttps_epi32(_mm256_mul_ps(
        t, f8_set(1 / pk->tile->slice))), _mm256_setzero_si256()),
        _mm256_set1_epi32(pk->tile->slices - 1));
    int slices[LANES];
    _mm256_storeu_si256((__m256i *)slices, slice);
    FLOPS8(MUL, 1);
    for (int left = _mm256_movemask_ps(active); left;) {
        int i = slices[__builtin_ctz((unsigned)left)];
        f8 lanes = _mm256_and_ps(active, _mm256_castsi256_ps(
            _mm256_cmpeq_epi32(slice, _mm256_set1_epi32(i))));
        left &= ~_mm256_movemask_ps(lanes);
        search8 s = nearest_in_slice(pk, i, t, bound, lanes, q);
        /* rounding beat the bound: search those rays again without one */
        f8 redo = _mm256_and_ps(lanes, _mm256_andnot_ps(f8_lt(s.dist, bound),
                                                        f8_lt(bound, f8_set(INFINITY))));
        if (!_mm256_testz_ps(redo, redo))
            s = nearest_in_slice(pk, i, t, f8_select(redo, f8_set(INFINITY), bound), lanes, q);
        q.dist = f8_select(lanes, s.dist, q.dist);
        q.id = _mm256_castps_si256(f8_select(lanes, _mm256_castsi256_ps(s.id),
                                             _mm256_castsi256_ps(q.id)));
        FLOPS8(CMP, 3);
    }
    return q;
}

static inline f8 lanes_running(f8 active, f8 t, f8 t_end, __m256i steps)
{
    f8 capped = _mm256_castsi256_ps(_mm256_cmpgt_epi32(_mm256_set1_epi32(MAX_STEPS), steps));
    FLOPS8(CMP, 1);
    return _mm256_and_ps(_mm256_and_ps(active, f8_lt(t, t_end)), capped);
}

static inline __m256i count_step(__m256i steps, f8 active)
{
    WORK(WORK_STEPS, __builtin_popcount((unsigned)_mm256_movemask_ps(active)));
    return _mm256_sub_epi32(steps, _mm256_castps_si256(active)); /* active lanes are -1 */
}

/* next_step_bound() of step_bound.h, eight lanes */
static inline f8 step_bound8(f8 d)
{
#ifdef NO_STEP_BOUND
    (void)d;
    return f8_set(INFINITY);
#else
    FLOPS8(MUL, 1);
    return _mm256_mul_ps(f8_set(next_step_bound(1)), d);
#endif
}

void march_primary(packet *pk, hit out[LANES])
{
    const ray8 *r = pk->r;
    const reach thr = hit_reach();
    f8 t = f8_load(r->t_min), t_end = _mm256_min_ps(f8_load(r->t_max), f8_load(pk->done));
    f8 bound = f8_set(INFINITY), t_hit = f8_set(MAX_DISTANCE);
    __m256i steps = _mm256_setzero_si256(), id = _mm256_set1_epi32(-1);
    f8 active = lanes_running(lane_mask(r->lanes), t, t_end, steps);
    while (!_mm256_testz_ps(active, active)) {
        search8 q = nearest8(pk, t, bound, active);
        steps = count_step(steps, active);
        f8 hit_now = _mm256_and_ps(active, _mm256_cmp_ps(
            q.dist, _mm256_fmadd_ps(f8_set(thr.b), t, f8_set(thr.a)), _CMP_LE_OQ));
        id = _mm256_castps_si256(f8_select(hit_now, _mm256_castsi256_ps(q.id),
                                           _mm256_castsi256_ps(id)));
        t_hit = f8_select(hit_now, t, t_hit);
        active = _mm256_andnot_ps(hit_now, active);
        t = f8_select(active, _mm256_add_ps(t, q.dist), t);
        bound = step_bound8(q.dist);
        active = lanes_running(active, t, t_end, steps);
        FLOPS8(FMA, 1);
        FLOPS8(ADD, 1);
        FLOPS8(CMP, 1);
    }
    int ids[LANES], counts[LANES];
    float ts[LANES];
    _mm256_storeu_si256((__m256i *)ids, id);
    _mm256_storeu_si256((__m256i *)counts, steps);
    _mm256_storeu_ps(ts, t_hit);
    for (int j = 0; j < LANES; j++) out[j] = (hit){ids[j], ts[j], counts[j]};
}

void march_shadow(packet *pk, float out[LANES])
{
    const ray8 *r = pk->r;
    const reach thr = hit_reach();
    f8 t = f8_load(r->t_min), t_end = _mm256_min_ps(f8_load(r->t_max), f8_load(pk->done));
    f8 bound = f8_set(INFINITY), res = f8_set(1);
    __m256i steps = _mm256_setzero_si256();
    f8 active = lanes_running(lane_mask(r->lanes), t, t_end, steps);
    while (!_mm256_testz_ps(active, active)) {
        search8 q = nearest8(pk, t, bound, active);
        steps = count_step(steps, active);
        f8 blocked = _mm256_and_ps(active, _mm256_cmp_ps(
            q.dist, _mm256_fmadd_ps(f8_set(thr.b), t, f8_set(thr.a)), _CMP_LE_OQ));
        active = _mm256_andnot_ps(blocked, active);
        res = f8_select(blocked, _mm256_setzero_ps(), res);
        f8 dark = _mm256_div_ps(_mm256_mul_ps(f8_set(SHADOW_K), q.dist), t);
        res = f8_select(active, _mm256_min_ps(dark, res), res);
        t = f8_select(active, _mm256_add_ps(t, q.dist), t);
        bound = step_bound8(q.dist);
        active = lanes_running(active, t, t_end, steps);
        FLOPS8(FMA, 1);
        FLOPS8(ADD, 1);
        FLOPS8(CMP, 2);
        FLOPS8(MUL, 1);
        FLOPS8(DIV, 1);
    }
    _mm256_storeu_ps(out, res);
}

/* For tests and tools: the march never asks for the distance at a world point. Every
 * shape is evaluated, kind by kind (ties: the kind first in shape_kind, the lower index). */
real scene_distance(const scene *s, vec3 p, int *nearest)
{
    real best = INFINITY;
    *nearest = -1;
    for (int k = 0; k < KIND_COUNT; k++) {
        for (int i = 0; i < s->of_kind[k].count; i++) {
            const shape *sh = &s->of_kind[k].items[i];
            real d = shape_distance((shape_kind)k, sh, to_object(sh, p));
            WORK(WORK_EXACT, 1);
            FLOPS(CMP, 1);
            if (d < best) best = d, *nearest = sh->id;
        }
    }
    return best;
}

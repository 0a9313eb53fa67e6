/* cull.c: per tile, the shapes its rays can need, slice by slice. Every test is
 * conservative: it may keep a shape that is not needed, never the other way round, and
 * a slack of ROUNDING times the distances involved covers the rounding of the march. */
#include <stdlib.h>

#include "cull.h"
#include "sdf.h"
#include "sdf8.h"

#define ROUNDING 1e-4f /* relative slack of every test, far above float rounding */

static inline vec3 v3_cross(vec3 a, vec3 b)
{
    FLOPS(MUL, 3);
    FLOPS_MADD(3);
    return v3(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x);
}

ray_cone primary_cone(const camera *cam, int x0, int y0, int x1, int y1)
{
    /* the image-plane points (camera space, z = 1) of the corner pixels' centres */
    vec3 lo = camera_plane_point(cam, x0 + (real)0.5, y1 - (real)0.5);
    vec3 hi = camera_plane_point(cam, x1 - (real)0.5, y0 + (real)0.5);
    vec3 axis = v3_normalize(v3((lo.x + hi.x) / 2, (lo.y + hi.y) / 2, 1));
    real spread = 0;
    for (int i = 0; i < 4; i++) {
        vec3 corner = v3_normalize(v3(i & 1 ? hi.x : lo.x, i & 2 ? hi.y : lo.y, 1));
        spread = real_max(spread, v3_length(v3_sub(corner, axis)));
    }
    FLOPS(ADD, 4);
    FLOPS(MUL, 2);
    /* every ray direction lies within `spread` (a chord) of the axis direction */
    return (ray_cone){cam->position, mat3_apply(&cam->rotation, axis), 0,
                      spread * (1 + ROUNDING) + ROUNDING * 1e-2f, MAX_DISTANCE};
}

ray_cone shadow_cone(vec3 centre, real radius, vec3 light)
{
    vec3 to_light = v3_sub(light, centre);
    real length = v3_length(to_light);
    ray_cone c = {centre, v3(0, 0, 1), radius * (1 + ROUNDING), 2, length + radius};
    /* from p within radius of the centre the light lies within asin(radius / length) of
     * the axis; the chord is shorter than the angle */
    if (length > radius) {
        c.axis = v3_scale(to_light, 1 / length);
        c.spread = asin(radius / length) * (1 + ROUNDING) + ROUNDING * 1e-2f;
        FLOPS(TAN, 1); /* asin: as costly as a tan */
        FLOPS(DIV, 1);
    }
    c.length = c.length * (1 + ROUNDING) + ROUNDING;
    FLOPS_MADD(2);
    return c;
}

int tile_shapes_init(tile_shapes *t, const scene *s)
{
    int n = 0;
    for (int k = 0; k < KIND_COUNT; k++) n += s->of_kind[k].count;
    size_t room = (size_t)(n ? n : 1);
    *t = (tile_shapes){.shape = malloc(room * sizeof *t->shape),
                       .reach = malloc(room * sizeof(int)),
                       .first = malloc((MAX_SLICES * KIND_COUNT + 1) * sizeof(int)),
                       .index = malloc(room * sizeof(int)),
                       .upper = aligned_alloc(32, MAX_SLICES * sizeof(float)),
                       .key = malloc(room * sizeof(int)), .pos = malloc(room * sizeof(int)),
                       .room = (int)room, .all = malloc(room * sizeof *t->all),
                       .kind = malloc(room * sizeof *t->kind),
                       .centre = malloc(room * sizeof(float)),
                       .along = malloc(room * sizeof(float)),
                       .off = malloc(room * sizeof(float)), .near = malloc(room),
                       .best = aligned_alloc(32, MAX_SLICES * sizeof(int)),
                       .mid = aligned_alloc(32, MAX_SLICES * sizeof(float)),
                       .radius = aligned_alloc(32, MAX_SLICES * sizeof(float))};
    if (!t->shape || !t->reach || !t->first || !t->index || !t->upper || !t->key ||
        !t->pos || !t->all || !t->kind || !t->centre || !t->along || !t->off || !t->near ||
        !t->best || !t->mid || !t->radius) {
        tile_shapes_free(t);
        return -1;
    }
    /* d(c) of every shape, for the upper bound d(q) <= d(c) + |q - c| */
    for (int k = 0, g = 0; k < KIND_COUNT; k++) {
        for (int i = 0; i < s->of_kind[k].count; i++, g++) {
            t->all[g] = &s->of_kind[k].items[i];
            t->kind[g] = (shape_kind)k;
            t->centre[g] = k == KIND_PLANE ? 0 : shape_distance((shape_kind)k, t->all[g],
                                                                v3(0, 0, 0));
        }
    }
    t->total = n;
    return 0;
}

void tile_shapes_free(tile_shapes *t)
{
    free(t->shape);
    free(t->reach);
    free(t->first);
    free(t->index);
    free(t->upper);
    free(t->key);
    free(t->pos);
    free(t->all);
    free(t->kind);
    free(t->centre);
    free(t->along);
    free(t->off);
    free(t->near);
    free(t->best);
    free(t->mid);
    free(t->radius);
    *t = (tile_shapes){0};
}

/* min over t in [0, c->length) of |v - t axis| - slope t, v relative to the apex: convex
 * in t, smallest at t = along + off slope / sqrt(1 - slope^2) (slope < 1) */
static real cone_gap(const ray_cone *c, real along, real off, real slope)
{
    real t = slope < 1 ? real_clamp(along + off * slope / sqrt(1 - slope * slope), 0,
                                    c->length) : c->length;
    FLOPS(MUL, 5);
    FLOPS(ADD, 4);
    FLOPS(SQRT, 2);
    FLOPS(DIV, 1);
    FLOPS(CMP, 2);
    return sqrt((along - t) * (along - t) + off * off) - slope * t;
}

/* Whether a ray of the cone can come within reach of the shape, and until when at most. */
static int within_reach(const ray_cone *c, const shape *sh, shape_kind kind, reach rc,
                        real along, real off, real *until)
{
    WORK(WORK_BOUND, 1);
    FLOPS(CMP, 2);
    if (kind == KIND_PLANE) {
        /* h(q) >= h(apex + t axis) - r0 - t spread, linear in t: test both ends */
        vec3 n = sh->params.plane.normal;
        real h0 = v3_dot(n, c->apex) - sh->params.plane.displacement - c->r0 - rc.a;
        real slope = v3_dot(n, c->axis) - c->spread - rc.b;
        real slack = ROUNDING * (1 + fabs(h0) + c->length);
        FLOPS(ADD, 6);
        FLOPS(MUL, 2);
        /* rays that move away from the plane leave its reach at -h0 / slope */
        *until = slope > 0 ? real_min(c->length, (slack - h0) / slope) : c->length;
        return h0 <= slack || h0 + slope * c->length <= slack;
    }
    /* |q - c| <= R + a + b t at some t; and as |q - c| >= t - |c - apex| - r0, only
     * while t (1 - b) <= |c - apex| + r0 + R + a */
    real dist = sqrt(along * along + off * off), radius = sh->bound_radius + rc.a + c->r0;
    real slack = ROUNDING * (1 + dist + radius);
    *until = rc.b < 1 ? (dist + radius + slack) / (1 - rc.b) : c->length;
    FLOPS(ADD, 6);
    FLOPS(MUL, 2);
    FLOPS(DIV, 1);
    FLOPS(SQRT, 1);
    return cone_gap(c, along, off, rc.b + c->spread) <= radius + slack;
}

/* The slice of t, clamped to [0, slices]: no float outside int reaches a cast, NaN gives 0. */
static inline int slice_of(real t, real slice, int slices)
{
    real x = t / slice;
    return x > 0 ? (x < slices ? (int)x : slices) : 0;
}

/* Grows a buffer of ints to `room` entries (keeping it on failure); 0 or -1. */
static int grow(int **buffer, int room)
{
    int *more = realloc(*buffer, (size_t)room * sizeof(int));
    if (!more) return -1;
    *buffer = more;
    return 0;
}

/* Appends position u to slice i's list of kind k; -1 out of memory. */
static int list_add(tile_shapes *t, int *n, int i, int k, int u)
{
    if (*n == t->room) {
        int room = 2 * t->room;
        if (grow(&t->key, room) || grow(&t->pos, room) || grow(&t->index, room)) return -1;
        t->room = room;
    }
    t->key[*n] = i * KIND_COUNT + k;
    t->pos[(*n)++] = u;
    return 0;
}

/* Every shape, in one slice as long as the rays, all of them within reach: stage 6's
 * search, for a cone that float arithmetic cannot slice. */
static int cull_nothing(const scene *s, tile_shapes *out)
{
    out->count = out->reaches = 0;
    out->slice = INFINITY, out->slices = 1;
    out->first[0] = 0;
    for (int k = 0; k < KIND_COUNT; k++) {
        for (int i = 0; i < s->of_kind[k].count; i++) {
            out->reach[out->reaches++] = out->count;
            out->index[out->count] = out->count;
            out->shape[out->count] = &s->of_kind[k].items[i];
            out->count++;
        }
        out->first[k + 1] = out->count;
    }
    return 0;
}

int cull(const scene *s, const ray_cone *c, reach rc, tile_shapes *out)
{
    const int n_all = out->total, planes = s->of_kind[KIND_PLANE].count;
    /* 1. each shape's place about the axis, and whether it can stop or darken a ray:
     * the slices end where the last of those can */
    real done = 0;
    for (int g = 0; g < n_all; g++) {
        const shape *sh = out->all[g];
        real along = 0, off = 0, until;
        if (g >= planes) {
            vec3 v = v3_sub(sh->position, c->apex);
            along = v3_dot(v, c->axis), off = v3_length(v3_cross(v, c->axis));
        }
        out->along[g] = along, out->off[g] = off;
        out->near[g] = (unsigned char)within_reach(c, sh, out->kind[g], rc, along, off, &until);
        if (out->near[g]) done = real_max(done, until);
    }
    done = real_min(done, c->length);
    if (!(c->length < INFINITY) || !(done < INFINITY))
        return cull_nothing(s, out); /* a cone beyond float range (a scene near FLT_MAX) */
    real slice = out->slice = real_max(SLICE, c->length / MAX_SLICES);
    int slices = out->slices = done > 0 ? slice_of(ceil(done / slice), 1, MAX_SLICES) : 0;
    /* slice i: every ray's point with t in it lies in the ball about apex + mid * axis;
     * the arrays are padded to whole vectors with slices that nothing can enter */
    for (int i = 0; i < (slices + LANES - 1) / LANES * LANES; i++) {
        out->mid[i] = (i + (real)0.5) * slice;
        out->radius[i] = c->r0 + (i + 1) * slice * c->spread + (real)0.5 * slice;
        out->upper[i] = -INFINITY;
        out->best[i] = -1;
        FLOPS_MADD(2);
    }
    real widest = slices ? out->radius[slices - 1] : 0;
    /* 2. U_i, an upper bound of the nearest distance in slice i: a plane gives one as
     * |h(q) - h(m)| <= |q - m|, a shape as d(q) <= d(c) + |q - c|, and then the exact
     * distance at the middle of the shape that gave the best: d(q) <= d(m) + |q - m| */
    real upper_most = 0;
    for (int i = 0; i < slices; i++) {
        vec3 m = v3_madd(c->apex, c->axis, out->mid[i]);
        real u = INFINITY;
        for (int g = 0; g < planes; g++)
            u = real_min(u, shape_distance(KIND_PLANE, out->all[g], m));
        out->upper[i] = u + out->radius[i];
        upper_most = real_max(upper_most, out->upper[i]);
    }
    for (int g = planes; g < n_all; g++) {
        real along = out->along[g], off = out->off[g];
        WORK(WORK_BOUND, 1);
        if (off + out->centre[g] >= upper_most) continue; /* lowers no U_i */
        int lo = 0, hi = slices;
        if (upper_most < INFINITY) {
            lo = slice_of(along - upper_most, slice, slices);
            hi = slice_of(along + upper_most + slice, slice, slices);
        }
        /* eight slices at a time: |m - c| + d(c) + radius < U_i, squared */
        f8 centre = f8_set(out->centre[g]), off2 = f8_set(off * off);
        for (int i = lo / LANES * LANES; i < hi; i += LANES) {
            f8 dt = _mm256_sub_ps(f8_load(out->mid + i), f8_set(along));
            f8 dist2 = _mm256_fmadd_ps(dt, dt, off2), rad = f8_load(out->radius + i);
            f8 up = f8_load(out->upper + i);
            f8 room = _mm256_sub_ps(_mm256_sub_ps(up, centre), rad);
            f8 lower = _mm256_and_ps(_mm256_cmp_ps(room, _mm256_setzero_ps(), _CMP_GT_OQ),
                                     f8_lt(dist2, _mm256_mul_ps(room, room)));
            FLOPS8(FMA, 1);
            FLOPS8(ADD, 3);
            FLOPS8(MUL, 1);
            FLOPS8(CMP, 2);
            if (_mm256_testz_ps(lower, lower)) continue;
            f8 u = _mm256_add_ps(_mm256_add_ps(_mm256_sqrt_ps(dist2), centre), rad);
            _mm256_store_ps(out->upper + i, f8_select(lower, u, up));
            __m256i best = _mm256_load_si256((const __m256i *)(out->best + i));
            _mm256_store_si256((__m256i *)(out->best + i), _mm256_castps_si256(f8_select(
                lower, _mm256_castsi256_ps(_mm256_set1_epi32(g)), _mm256_castsi256_ps(best))));
            FLOPS8(SQRT, 1);
            FLOPS8(ADD, 2);
        }
    }
    upper_most = 0;
    for (int i = 0; i < slices; i++) {
        int g = out->best[i];
        if (g >= 0) {
            vec3 m = v3_madd(c->apex, c->axis, out->mid[i]);
            const shape *sh = out->all[g];
            real d = shape_distance(out->kind[g], sh, to_object(sh, m)) + out->radius[i];
            WORK(WORK_EXACT, 1);
            out->upper[i] = real_min(out->upper[i], d);
        }
        upper_most = real_max(upper_most, out->upper[i]);
    }
    /* 3. the lists: a shape joins slice i's when its enclosing sphere comes within U_i of
     * the slice's ball: |m - c| - radius - R <= U_i (a lower bound against an upper) */
    int n = 0;
    out->count = out->reaches = 0;
    for (int g = 0; g < n_all; g++) {
        const shape *sh = out->all[g];
        int u = out->count, listed = 0;
        if (g < planes) { /* unbounded, and cheap: in every list */
            for (int i = 0; i < slices; i++, listed = 1)
                if (list_add(out, &n, i, KIND_PLANE, u)) return -1;
        } else {
            real along = out->along[g], off = out->off[g], r = sh->bound_radius;
            real slack = ROUNDING * (1 + fabs(along) + off + r + widest + fabs(upper_most));
            real wide = upper_most + r + widest + slack;
            WORK(WORK_BOUND, 1);
            FLOPS(ADD, 8);
            FLOPS(CMP, 1);
            if (off <= wide) {
                real half = sqrt(wide * wide - off * off);
                int lo = upper_most < INFINITY ? slice_of(along - half, slice, slices) : 0;
                int hi = upper_most < INFINITY ? slice_of(along + half + slice, slice, slices)
                                               : slices;
                /* eight slices at a time: |m - c|^2 <= (U_i + radius + R)^2 */
                f8 off2 = f8_set(off * off), pad = f8_set(r + slack);
                for (int i = lo / LANES * LANES; i < hi; i += LANES) {
                    f8 dt = _mm256_sub_ps(f8_load(out->mid + i), f8_set(along));
                    f8 lim = _mm256_add_ps(_mm256_add_ps(f8_load(out->upper + i),
                                                         f8_load(out->radius + i)), pad);
                    f8 in = _mm256_and_ps(_mm256_cmp_ps(_mm256_fmadd_ps(dt, dt, off2),
                                                        _mm256_mul_ps(lim, lim), _CMP_LE_OQ),
                                          _mm256_cmp_ps(lim, _mm256_setzero_ps(), _CMP_GE_OQ));
                    FLOPS8(FMA, 1);
                    FLOPS8(ADD, 3);
                    FLOPS8(MUL, 1);
                    FLOPS8(CMP, 2);
                    for (int bits = _mm256_movemask_ps(in); bits; bits &= bits - 1) {
                        if (list_add(out, &n, i + __builtin_ctz((unsigned)bits), out->kind[g], u))
                            return -1;
                        listed = 1;
                    }
                }
            }
        }
        if (listed || out->near[g]) {
            out->shape[out->count++] = sh;
            if (out->near[g]) out->reach[out->reaches++] = u;
        }
    }
    /* 4. the entries by slice and kind, stably (a counting sort): each list stays in
     * search order */
    int *first = out->first, cursor[MAX_SLICES * KIND_COUNT];
    int keys = slices * KIND_COUNT;
    for (int i = 0; i <= keys; i++) first[i] = 0;
    for (int e = 0; e < n; e++) first[out->key[e] + 1]++;
    for (int i = 0; i < keys; i++) cursor[i] = first[i], first[i + 1] += first[i];
    for (int e = 0; e < n; e++) out->index[cursor[out->key[e]]++] = out->pos[e];
    return 0;
}

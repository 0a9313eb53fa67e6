/* testlib.h: what the C unit tests share. A seeded random generator, scenes built in C,
 * and the ground truth: the exact signed distance to each kind of object, in double
 * precision, computed from its geometry (closest points on faces, edges, discs and
 * polygons), not from the renderer's formulas.
 *
 * The tests see a stage only through common/stage.h, so they hold for every stage.
 * Header only (static functions), so that tests/labN/ may include it as well. */
#ifndef TESTLIB_H
#define TESTLIB_H

#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "stage.h"

/* ---- random numbers: splitmix64, so every run and every machine draws the same ---- */

typedef struct {
    uint64_t state;
} rng;

static inline rng rng_seeded(uint64_t seed) { return (rng){seed * 0x9E3779B97F4A7C15u + 1}; }

static inline uint64_t rng_next(rng *r)
{
    uint64_t z = (r->state += 0x9E3779B97F4A7C15u);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9u;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBu;
    return z ^ (z >> 31);
}

/* uniform in [lo, hi) */
static inline double rng_uniform(rng *r, double lo, double hi)
{
    return lo + (hi - lo) * (double)(rng_next(r) >> 11) * 0x1.0p-53;
}

static inline int rng_int(rng *r, int n) { return (int)(rng_next(r) % (uint64_t)n); }

/* ---- double-precision vectors ---- */

typedef struct {
    double x, y, z;
} dvec;

static inline dvec dv(double x, double y, double z) { return (dvec){x, y, z}; }
static inline dvec dv_of(vec3 v) { return dv(v.x, v.y, v.z); }
static inline vec3 dv_to_vec3(dvec v) { return v3((real)v.x, (real)v.y, (real)v.z); }
static inline dvec dv_add(dvec a, dvec b) { return dv(a.x + b.x, a.y + b.y, a.z + b.z); }
static inline dvec dv_sub(dvec a, dvec b) { return dv(a.x - b.x, a.y - b.y, a.z - b.z); }
static inline dvec dv_scale(dvec a, double s) { return dv(a.x * s, a.y * s, a.z * s); }
static inline double dv_dot(dvec a, dvec b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
static inline double dv_len(dvec a) { return sqrt(dv_dot(a, a)); }
static inline dvec dv_cross(dvec a, dvec b)
{
    return dv(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x);
}
static inline dvec dv_unit(dvec a)
{
    double n = dv_len(a);
    return n > 0 ? dv_scale(a, 1 / n) : dv(1, 0, 0);
}

/* a unit vector uniform on the sphere */
static inline dvec rng_direction(rng *r)
{
    for (;;) {
        dvec v = dv(rng_uniform(r, -1, 1), rng_uniform(r, -1, 1), rng_uniform(r, -1, 1));
        double n = dv_len(v);
        if (n > 1e-3 && n <= 1) return dv_scale(v, 1 / n);
    }
}

/* ---- objects and scenes built in C ---- */

static inline object_desc obj_base(shape_kind kind, dvec pos, dvec rot_deg)
{
    object_desc o;
    memset(&o, 0, sizeof o);
    o.kind = kind;
    o.position = dv_to_vec3(pos);
    o.rotation = dv_to_vec3(rot_deg);
    o.mat = (material){v3(0.5f, 0.5f, 0.5f), 0.5f, 15};
    return o;
}

/* A random object of `kind` with random valid parameters, randomly placed and rotated.
 * Positions spread like the benchmark scenes' (z up to 17.5), rotations over full turns.
 * Tori are ring tori (r1 >= r2), as the scene generator makes them. */
static inline object_desc random_object(rng *r, shape_kind kind)
{
    dvec pos = dv(rng_uniform(r, -8, 8), rng_uniform(r, -4, 4), rng_uniform(r, -2, 17.5));
    dvec rot = dv(rng_uniform(r, 0, 360), rng_uniform(r, 0, 360), rng_uniform(r, 0, 360));
    object_desc o = obj_base(kind, pos, rot);
    switch (kind) {
    case KIND_PLANE: {
        dvec n = rng_direction(r);
        o.p.plane.normal = dv_to_vec3(n);
        o.p.plane.displacement = (real)rng_uniform(r, -5, 5);
        break;
    }
    case KIND_SPHERE: o.p.sphere.radius = (real)rng_uniform(r, 0.05, 2); break;
    case KIND_BOX:
        o.p.box.extents = v3((real)rng_uniform(r, 0.02, 2), (real)rng_uniform(r, 0.02, 2),
                             (real)rng_uniform(r, 0.02, 2));
        break;
    case KIND_TORUS:
        o.p.torus.r2 = (real)rng_uniform(r, 0.02, 1);
        o.p.torus.r1 = o.p.torus.r2 + (real)rng_uniform(r, 0, 1.5);
        break;
    case KIND_CONE: {
        /* one cone in four has a point at the bottom, one in four at the top */
        int apex = rng_int(r, 4);
        o.p.cone.r1 = apex == 0 ? 0 : (real)rng_uniform(r, 0.02, 1.5);
        o.p.cone.r2 = apex == 1 ? 0 : (real)rng_uniform(r, 0.02, 1.5);
        o.p.cone.h = (real)rng_uniform(r, 0.05, 1.5);
        break;
    }
    case KIND_OCTAHEDRON: o.p.octahedron.s = (real)rng_uniform(r, 0.05, 2); break;
    default: break;
    }
    return o;
}

/* A scene of n objects (copied) with one light; free with scene_free + free(d->objects). */
static inline scene *build_scene(scene_desc *d, const object_desc *objs, int n)
{
    static light_desc light = {{0, 100, 0}, {200, 200, 200}};
    memset(d, 0, sizeof *d);
    d->camera = (camera_desc){30, v3(0, 0, 0), v3(0, 0, 0)};
    d->lights = &light;
    d->light_count = 1;
    d->objects = calloc((size_t)(n ? n : 1), sizeof *objs);
    if (!d->objects) return NULL;
    if (n > 0) memcpy(d->objects, objs, sizeof *objs * (size_t)n);
    d->object_count = n;
    return scene_build(d);
}

static inline void free_scene(scene *s, scene_desc *d)
{
    scene_free(s);
    free(d->objects);
    d->objects = NULL;
}

/* ---- ground truth ---- */

/* An object as the ground truth sees it: every value of its description, in double. */
typedef struct {
    shape_kind kind;
    dvec pos;
    double rot[3][3]; /* object -> world, R = Rz Ry Rx, from the same degrees */
    double a, b, c;   /* sphere r; torus r1 r2; cone r1 r2 h; octahedron s; plane disp. */
    dvec v;           /* box extents; plane unit normal */
} truth_obj;

/* The ground truth at one point: signed distance, the closest surface point, the
 * gradient of the distance (unit, outward), and `edge`: how far the closest point lies
 * from an edge, rim, apex or crease of the surface (for a torus also how far the point
 * lies from its axis), near which the gradient turns fast or jumps; INFINITY when
 * nothing of the kind exists. */
typedef struct {
    double d;
    dvec closest;
    dvec grad;
    double edge;
} truth;

static inline truth_obj truth_of(const object_desc *o)
{
    truth_obj t;
    memset(&t, 0, sizeof t);
    t.kind = o->kind;
    t.pos = dv_of(o->position);
    const double k = 3.14159265358979323846 / 180;
    double x = o->rotation.x * k, y = o->rotation.y * k, z = o->rotation.z * k;
    double cx = cos(x), sx = sin(x), cy = cos(y), sy = sin(y), cz = cos(z), sz = sin(z);
    /* Rz * Ry * Rx, written out */
    double m[3][3] = {{cz * cy, cz * sy * sx - sz * cx, cz * sy * cx + sz * sx},
                      {sz * cy, sz * sy * sx + cz * cx, sz * sy * cx - cz * sx},
                      {-sy, cy * sx, cy * cx}};
    memcpy(t.rot, m, sizeof m);
    switch (o->kind) {
    case KIND_PLANE:
        t.v = dv_unit(dv_of(o->p.plane.normal));
        t.a = o->p.plane.displacement;
        break;
    case KIND_SPHERE: t.a = o->p.sphere.radius; break;
    case KIND_BOX: t.v = dv_of(o->p.box.extents); break;
    case KIND_TORUS: t.a = o->p.torus.r1, t.b = o->p.torus.r2; break;
    case KIND_CONE: t.a = o->p.cone.r1, t.b = o->p.cone.r2, t.c = o->p.cone.h; break;
    case KIND_OCTAHEDRON: t.a = o->p.octahedron.s; break;
    default: break;
    }
    return t;
}

/* Spheres, planes and rings are smooth; one number for "no edge anywhere". */
#define TRUTH_SMOOTH INFINITY

static inline dvec truth_to_object(const truth_obj *t, dvec p)
{
    dvec q = dv_sub(p, t->pos);
    return dv(t->rot[0][0] * q.x + t->rot[1][0] * q.y + t->rot[2][0] * q.z,
              t->rot[0][1] * q.x + t->rot[1][1] * q.y + t->rot[2][1] * q.z,
              t->rot[0][2] * q.x + t->rot[1][2] * q.y + t->rot[2][2] * q.z);
}

static inline dvec truth_rotate(const truth_obj *t, dvec v)
{
    return dv(t->rot[0][0] * v.x + t->rot[0][1] * v.y + t->rot[0][2] * v.z,
              t->rot[1][0] * v.x + t->rot[1][1] * v.y + t->rot[1][2] * v.z,
              t->rot[2][0] * v.x + t->rot[2][1] * v.y + t->rot[2][2] * v.z);
}

static inline dvec truth_to_world(const truth_obj *t, dvec q)
{
    return dv_add(truth_rotate(t, q), t->pos);
}

/* 2D helpers for the solids of revolution (torus, cone): the meridian plane through the
 * axis y and the point, coordinates (rho, y) with rho the signed distance from the axis. */
typedef struct {
    double x, y;
} dvec2;

static inline double d2_len(double x, double y) { return sqrt(x * x + y * y); }

/* The closest point to (px, py) on the segment a-b. */
static inline dvec2 d2_closest_on_segment(dvec2 p, dvec2 a, dvec2 b)
{
    double ex = b.x - a.x, ey = b.y - a.y, l2 = ex * ex + ey * ey;
    double u = l2 > 0 ? ((p.x - a.x) * ex + (p.y - a.y) * ey) / l2 : 0;
    u = u < 0 ? 0 : u > 1 ? 1 : u;
    return (dvec2){a.x + u * ex, a.y + u * ey};
}

/* Even-odd point-in-polygon test. */
static inline int d2_inside_polygon(dvec2 p, const dvec2 *v, int n)
{
    int inside = 0;
    for (int i = 0, j = n - 1; i < n; j = i++)
        if ((v[i].y > p.y) != (v[j].y > p.y) &&
            p.x < (v[j].x - v[i].x) * (p.y - v[i].y) / (v[j].y - v[i].y) + v[i].x)
            inside = !inside;
    return inside;
}

/* Lifts a meridian-plane closest point back to object space, around the axis through q. */
static inline dvec lift_meridian(dvec q, dvec2 c)
{
    double rho = sqrt(q.x * q.x + q.z * q.z);
    double ux = rho > 0 ? q.x / rho : 1, uz = rho > 0 ? q.z / rho : 0;
    return dv(c.x * ux, c.y, c.x * uz);
}

/* Fills closest/grad from a local closest point c (object space) and the signed distance. */
static inline truth truth_finish(const truth_obj *t, dvec q, dvec c, double d, double edge)
{
    truth r;
    r.d = d;
    r.edge = edge;
    r.closest = truth_to_world(t, c);
    dvec away = dv_sub(q, c); /* from the surface to the point */
    r.grad = truth_rotate(t, dv_unit(d < 0 ? dv_scale(away, -1) : away));
    return r;
}

static inline truth truth_box(const truth_obj *t, dvec q)
{
    double p[3] = {q.x, q.y, q.z}, e[3] = {t->v.x, t->v.y, t->v.z}, c[3];
    int outside = 0;
    for (int i = 0; i < 3; i++) {
        c[i] = p[i] < -e[i] ? -e[i] : p[i] > e[i] ? e[i] : p[i];
        outside |= c[i] != p[i];
    }
    double d;
    if (outside) {
        d = d2_len(d2_len(p[0] - c[0], p[1] - c[1]), p[2] - c[2]);
    } else {
        int k = 0; /* the nearest face */
        for (int i = 1; i < 3; i++)
            if (e[i] - fabs(p[i]) < e[k] - fabs(p[k])) k = i;
        d = -(e[k] - fabs(p[k]));
        c[k] = p[k] < 0 ? -e[k] : e[k];
    }
    /* distance from the closest point to the nearest edge of the box: along the faces
     * that the point lies on, how far each other coordinate is from its bound */
    int on_face = 0;
    double edge = INFINITY;
    for (int i = 0; i < 3; i++) on_face += fabs(c[i]) == e[i];
    if (on_face >= 2) {
        edge = 0;
    } else {
        for (int i = 0; i < 3; i++)
            if (fabs(c[i]) != e[i] && e[i] - fabs(c[i]) < edge) edge = e[i] - fabs(c[i]);
    }
    return truth_finish(t, q, dv(c[0], c[1], c[2]), d, edge);
}

/* Torus: in the meridian plane the solid is two discs of radius r2 centred at
 * (+-r1, 0); when r1 < r2 they overlap (a spindle torus) and the boundary of their union
 * has two creases on the axis. Candidates for the closest boundary point: the radial
 * projection onto each circle that is not inside the other disc, and the creases. */
static inline truth truth_torus(const truth_obj *t, dvec q)
{
    double big = t->a, r = t->b;
    double rho = sqrt(q.x * q.x + q.z * q.z);
    dvec2 p = {rho, q.y};
    double centre[2] = {big, -big};
    double best = INFINITY;
    dvec2 bestc = {big + r, 0};
    int inside = 0;
    for (int i = 0; i < 2; i++) {
        double dx = p.x - centre[i], dy = p.y, n = d2_len(dx, dy);
        inside |= n < r;
        dvec2 c = n > 0 ? (dvec2){centre[i] + r * dx / n, r * dy / n}
                        : (dvec2){centre[i] + r, 0};
        double other = d2_len(c.x - centre[1 - i], c.y);
        if (other < r * (1 - 1e-12) && big > 0) continue; /* inside the other disc */
        double dist = d2_len(p.x - c.x, p.y - c.y);
        if (dist < best) best = dist, bestc = c;
    }
    double crease = INFINITY;
    if (big < r && big > 0) {
        double hy = sqrt(r * r - big * big);
        for (int s = -1; s <= 1; s += 2) {
            double dist = d2_len(p.x, p.y - s * hy);
            if (dist < best) best = dist, bestc = (dvec2){0, s * hy};
        }
        crease = fmin(d2_len(bestc.x, bestc.y - hy), d2_len(bestc.x, bestc.y + hy));
    }
    /* on the axis every meridian plane meets, so the gradient jumps there too */
    double edge = fmin(crease, rho);
    return truth_finish(t, q, lift_meridian(q, bestc), inside ? -best : best, edge);
}

/* Capped cone: in the meridian plane the solid is the trapezoid (-r1, -h), (r1, -h),
 * (r2, h), (-r2, h). Distance to its four edges, signed by point-in-polygon. */
static inline truth truth_cone(const truth_obj *t, dvec q)
{
    double r1 = t->a, r2 = t->b, h = t->c;
    dvec2 v[4] = {{-r1, -h}, {r1, -h}, {r2, h}, {-r2, h}};
    dvec2 p = {sqrt(q.x * q.x + q.z * q.z), q.y};
    double best = INFINITY;
    dvec2 bestc = v[0];
    for (int i = 0; i < 4; i++) {
        dvec2 c = d2_closest_on_segment(p, v[i], v[(i + 1) % 4]);
        double dist = d2_len(p.x - c.x, p.y - c.y);
        if (dist < best) best = dist, bestc = c;
    }
    double edge = INFINITY; /* the rims and apexes are the trapezoid's corners */
    for (int i = 0; i < 4; i++) edge = fmin(edge, d2_len(bestc.x - v[i].x, bestc.y - v[i].y));
    int inside = d2_inside_polygon(p, v, 4);
    return truth_finish(t, q, lift_meridian(q, bestc), inside ? -best : best, edge);
}

/* The closest point on triangle abc to p (Ericson, Real-Time Collision Detection 5.1.5). */
static inline dvec closest_on_triangle(dvec p, dvec a, dvec b, dvec c)
{
    dvec ab = dv_sub(b, a), ac = dv_sub(c, a), ap = dv_sub(p, a);
    double d1 = dv_dot(ab, ap), d2 = dv_dot(ac, ap);
    if (d1 <= 0 && d2 <= 0) return a;
    dvec bp = dv_sub(p, b);
    double d3 = dv_dot(ab, bp), d4 = dv_dot(ac, bp);
    if (d3 >= 0 && d4 <= d3) return b;
    double vc = d1 * d4 - d3 * d2;
    if (vc <= 0 && d1 >= 0 && d3 <= 0) return dv_add(a, dv_scale(ab, d1 / (d1 - d3)));
    dvec cp = dv_sub(p, c);
    double d5 = dv_dot(ab, cp), d6 = dv_dot(ac, cp);
    if (d6 >= 0 && d5 <= d6) return c;
    double vb = d5 * d2 - d1 * d6;
    if (vb <= 0 && d2 >= 0 && d6 <= 0) return dv_add(a, dv_scale(ac, d2 / (d2 - d6)));
    double va = d3 * d6 - d5 * d4;
    if (va <= 0 && d4 - d3 >= 0 && d5 - d6 >= 0)
        return dv_add(b, dv_scale(dv_sub(c, b), (d4 - d3) / ((d4 - d3) + (d5 - d6))));
    double den = 1 / (va + vb + vc);
    return dv_add(a, dv_add(dv_scale(ab, vb * den), dv_scale(ac, vc * den)));
}

static inline double dist_to_segment(dvec p, dvec a, dvec b)
{
    dvec ab = dv_sub(b, a);
    double u = dv_dot(dv_sub(p, a), ab) / dv_dot(ab, ab);
    u = u < 0 ? 0 : u > 1 ? 1 : u;
    return dv_len(dv_sub(p, dv_add(a, dv_scale(ab, u))));
}

/* Octahedron: outside, the distance to the nearest of its eight triangles; inside, minus
 * the distance to the nearest face plane (a convex solid). */
static inline truth truth_octahedron(const truth_obj *t, dvec q)
{
    double s = t->a;
    double best = INFINITY;
    dvec bestc = q, tri[3] = {q, q, q};
    int inside = fabs(q.x) + fabs(q.y) + fabs(q.z) < s;
    for (int f = 0; f < 8; f++) {
        double sx = f & 1 ? -1 : 1, sy = f & 2 ? -1 : 1, sz = f & 4 ? -1 : 1;
        dvec a = dv(sx * s, 0, 0), b = dv(0, sy * s, 0), c = dv(0, 0, sz * s);
        dvec cl;
        double dist;
        if (inside) {
            dvec n = dv_scale(dv(sx, sy, sz), 1 / sqrt(3.0));
            dist = (s / sqrt(3.0)) - dv_dot(n, q);
            cl = dv_add(q, dv_scale(n, dist));
        } else {
            cl = closest_on_triangle(q, a, b, c);
            dist = dv_len(dv_sub(q, cl));
        }
        if (dist < best) best = dist, bestc = cl, tri[0] = a, tri[1] = b, tri[2] = c;
    }
    double edge = fmin(dist_to_segment(bestc, tri[0], tri[1]),
                       fmin(dist_to_segment(bestc, tri[1], tri[2]),
                            dist_to_segment(bestc, tri[2], tri[0])));
    return truth_finish(t, q, bestc, inside ? -best : best, edge);
}

/* The exact signed distance from world point p to the object, and the rest of `truth`. */
static inline truth truth_at(const truth_obj *t, dvec p)
{
    if (t->kind == KIND_PLANE) {
        truth r;
        r.d = dv_dot(t->v, p) - t->a;
        r.closest = dv_sub(p, dv_scale(t->v, r.d));
        r.grad = t->v;
        r.edge = TRUTH_SMOOTH;
        return r;
    }
    dvec q = truth_to_object(t, p);
    switch (t->kind) {
    case KIND_SPHERE: {
        double n = dv_len(q);
        dvec c = n > 0 ? dv_scale(q, t->a / n) : dv(t->a, 0, 0);
        return truth_finish(t, q, c, n - t->a, TRUTH_SMOOTH);
    }
    case KIND_BOX: return truth_box(t, q);
    case KIND_TORUS: return truth_torus(t, q);
    case KIND_CONE: return truth_cone(t, q);
    default: return truth_octahedron(t, q);
    }
}

/* The radius of a ball around the object's position that holds the whole object. */
static inline double truth_extent(const truth_obj *t)
{
    switch (t->kind) {
    case KIND_SPHERE: return t->a;
    case KIND_BOX: return dv_len(t->v);
    case KIND_TORUS: return t->a + t->b;
    case KIND_CONE: return d2_len(fmax(t->a, t->b), t->c);
    case KIND_OCTAHEDRON: return t->a;
    default: return 5;
    }
}

/* A random world point near the object: uniform in a cube around it of twice its
 * extent (every other point), or within 0.05 of its surface. */
static inline dvec random_point_near(rng *r, const truth_obj *t, int i)
{
    double e = truth_extent(t) * 1.5 + 0.2;
    dvec centre = t->kind == KIND_PLANE ? dv_scale(t->v, t->a) : t->pos;
    dvec p = dv_add(centre, dv(rng_uniform(r, -e, e), rng_uniform(r, -e, e),
                               rng_uniform(r, -e, e)));
    if (i % 2 == 0) return p;
    truth g = truth_at(t, p);
    return dv_add(g.closest, dv_scale(g.grad, rng_uniform(r, -0.05, 0.05)));
}

/* ---- tolerances ---- */

/* How far a float renderer's distance may lie from the truth at world point p.
 *
 * The renderer turns p into object space with a float matrix and evaluates the distance
 * in float. Each step rounds to half an ulp, 2^-24 relative (FLT_EPSILON / 2): the
 * transform rounds at the scale of |p| and |position| (three products and sums per row),
 * the rotation's angles are rounded to float radians before cos and sin, which moves an
 * object-space point by up to ~2^-24 * |angle in radians| * |q| per axis (angles are up
 * to 2 pi), and the distance function itself rounds at the scale of |q| and of the
 * object's size. So the error is a small multiple of FLT_EPSILON times
 * S = |p| + |position| + |q| + size + |d|. Measured over these tests, the worst case is
 * about 1.0 FLT_EPSILON * S on every stage of the ladder; the tolerance is 16 times that,
 * 16 FLT_EPSILON * S (1.9e-6 * S: 6e-5 for a point and an object 15 units out), room
 * for other orders of operations (FMA contraction, object-space rays, another compiler)
 * and still tight enough that a wrong formula (an error of 1e-3 at a size of 1) fails. */
#define TOL_ULPS 16

static inline double distance_tolerance(const truth_obj *t, dvec p, double d_true)
{
    double q = t->kind == KIND_PLANE ? fabs(t->a) : dv_len(dv_sub(p, t->pos));
    double scale = dv_len(p) + (t->kind == KIND_PLANE ? 0 : dv_len(t->pos)) + q +
                   truth_extent(t) + fabs(d_true);
    return TOL_ULPS * FLT_EPSILON * scale;
}

#endif

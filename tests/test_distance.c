/* test_distance.c: the distance functions of a stage, through common/stage.h only.
 *
 * Each kind is checked against the exact distance of testlib.h on random objects
 * (random valid parameters, random position, random rotation) at random points around
 * them: half uniform in a cube twice the object's size, half within 0.05 of its surface.
 * Tolerances are in testlib.h (distance_tolerance). */
#include <criterion/criterion.h>
#include <stdio.h>

#include "params.h"
#include "testlib.h"

enum { OBJECTS = 200, POINTS = 50 }; /* per kind: 10000 points */

static const char *kind_name(shape_kind k) { return shape_kind_names[k]; }

static void describe(char *buf, size_t n, const object_desc *o)
{
    const shape_params *p = &o->p;
    int w = snprintf(buf, n, "%s at (%.9g, %.9g, %.9g) rotated (%.9g, %.9g, %.9g) ",
                     kind_name(o->kind), o->position.x, o->position.y, o->position.z,
                     o->rotation.x, o->rotation.y, o->rotation.z);
    if (w < 0 || (size_t)w >= n) return;
    buf += w, n -= (size_t)w;
    switch (o->kind) {
    case KIND_PLANE:
        snprintf(buf, n, "normal (%.9g, %.9g, %.9g) displacement %.9g", p->plane.normal.x,
                 p->plane.normal.y, p->plane.normal.z, p->plane.displacement);
        break;
    case KIND_SPHERE: snprintf(buf, n, "radius %.9g", p->sphere.radius); break;
    case KIND_BOX:
        snprintf(buf, n, "extents (%.9g, %.9g, %.9g)", p->box.extents.x, p->box.extents.y,
                 p->box.extents.z);
        break;
    case KIND_TORUS: snprintf(buf, n, "r1 %.9g r2 %.9g", p->torus.r1, p->torus.r2); break;
    case KIND_CONE:
        snprintf(buf, n, "[r1, r2, h] [%.9g, %.9g, %.9g]", p->cone.r1, p->cone.r2, p->cone.h);
        break;
    default: snprintf(buf, n, "s %.9g", p->octahedron.s); break;
    }
}

/* What each property checks at one point; returns 1 when it holds, else fills why. */
typedef int (*point_check)(const scene *s, const truth_obj *t, rng *r, dvec p, char *why,
                           size_t n);

/* Runs `check` on POINTS points around each of OBJECTS random objects of `kind`, each
 * alone in a scene, and fails with the first counter-example and the number of them. */
static void for_random_objects(shape_kind kind, uint64_t seed, point_check check,
                               const char *property, int spindle_tori)
{
    rng r = rng_seeded(seed);
    int fails = 0, total = 0;
    char first[768] = "", why[256], what[320];
    for (int o = 0; o < OBJECTS; o++) {
        object_desc od = random_object(&r, kind);
        if (spindle_tori) od.p.torus.r1 = (real)rng_uniform(&r, 0, od.p.torus.r2);
        scene_desc d;
        scene *s = build_scene(&d, &od, 1);
        cr_assert(s, "scene_build returned NULL");
        truth_obj t = truth_of(&od);
        for (int i = 0; i < POINTS; i++) {
            vec3 pf = dv_to_vec3(random_point_near(&r, &t, i));
            total++;
            if (check(s, &t, &r, dv_of(pf), why, sizeof why)) continue;
            if (fails++ == 0) {
                describe(what, sizeof what, &od);
                snprintf(first, sizeof first, "%s, at (%.9g, %.9g, %.9g): %s", what, pf.x,
                         pf.y, pf.z, why);
            }
        }
        free_scene(s, &d);
    }
    cr_assert(fails == 0, "%s: %s fails at %d of %d points; first: %s", kind_name(kind),
              property, fails, total, first);
}

/* ---- exact distance ---- */

static int check_exact(const scene *s, const truth_obj *t, rng *r, dvec p, char *why,
                       size_t n)
{
    (void)r;
    truth g = truth_at(t, p);
    double d = scene_object_distance(s, 0, dv_to_vec3(p));
    double tol = distance_tolerance(t, p, g.d);
    if (fabs(d - g.d) <= tol) return 1;
    snprintf(why, n, "distance %.9g, exact %.9g, error %.3g > tolerance %.3g", d, g.d,
             fabs(d - g.d), tol);
    return 0;
}

#define KIND_TESTS(suite, fn, seed, property)                                               \
    Test(suite, plane) { for_random_objects(KIND_PLANE, seed + 0, fn, property, 0); }       \
    Test(suite, sphere) { for_random_objects(KIND_SPHERE, seed + 1, fn, property, 0); }     \
    Test(suite, box) { for_random_objects(KIND_BOX, seed + 2, fn, property, 0); }           \
    Test(suite, torus) { for_random_objects(KIND_TORUS, seed + 3, fn, property, 0); }       \
    Test(suite, cone) { for_random_objects(KIND_CONE, seed + 4, fn, property, 0); }         \
    Test(suite, octahedron) { for_random_objects(KIND_OCTAHEDRON, seed + 5, fn, property, 0); }

KIND_TESTS(distance, check_exact, 100, "the exact signed distance")

/* ---- sign: negative inside, positive outside ---- */

static int check_sign(const scene *s, const truth_obj *t, rng *r, dvec p, char *why,
                      size_t n)
{
    (void)r;
    truth g = truth_at(t, p);
    double d = scene_object_distance(s, 0, dv_to_vec3(p));
    if (fabs(g.d) <= distance_tolerance(t, p, g.d)) return 1; /* on the surface: either */
    if ((d < 0) == (g.d < 0) && d != 0) return 1;
    snprintf(why, n, "distance %.9g but the point is %s (exact %.9g)", d,
             g.d < 0 ? "inside" : "outside", g.d);
    return 0;
}

KIND_TESTS(sign, check_sign, 200, "the sign (inside < 0 < outside)")

Test(sign, centres_inside_and_far_points_outside)
{
    rng r = rng_seeded(250);
    for (int k = KIND_SPHERE; k < KIND_COUNT; k++) {
        for (int o = 0; o < 50; o++) {
            object_desc od = random_object(&r, (shape_kind)k);
            scene_desc d;
            scene *s = build_scene(&d, &od, 1);
            dvec far = dv_add(dv_of(od.position), dv_scale(rng_direction(&r), 50));
            real at_centre = scene_object_distance(s, 0, od.position);
            real at_far = scene_object_distance(s, 0, dv_to_vec3(far));
            free_scene(s, &d);
            /* a ring torus has its hole at the centre */
            if (k == KIND_TORUS)
                cr_assert(at_centre > 0, "torus: centre of the hole has distance %g <= 0",
                          at_centre);
            else
                cr_assert(at_centre < 0, "%s: its centre has distance %g >= 0",
                          kind_name((shape_kind)k), at_centre);
            cr_assert(at_far > 40, "%s: a point 50 from its centre has distance %g",
                      kind_name((shape_kind)k), at_far);
        }
    }
}

/* ---- Lipschitz: the distance never changes faster than the point moves ---- */

/* Relative slack: one part in 10^4 on top of the rounding of both ends. */
#define LIPSCHITZ_SLACK 1e-4

static int check_lipschitz(const scene *s, const truth_obj *t, rng *r, dvec p, char *why,
                           size_t n)
{
    /* a partner at a distance log-uniform in [1e-3, 2], in a random direction */
    double step = exp(rng_uniform(r, log(1e-3), log(2)));
    vec3 qf = dv_to_vec3(dv_add(p, dv_scale(rng_direction(r), step)));
    dvec q = dv_of(qf);
    double dp = scene_object_distance(s, 0, dv_to_vec3(p));
    double dq = scene_object_distance(s, 0, qf);
    double gap = dv_len(dv_sub(p, q));
    double allowed = gap * (1 + LIPSCHITZ_SLACK) + distance_tolerance(t, p, dp) +
                     distance_tolerance(t, q, dq);
    if (fabs(dp - dq) <= allowed) return 1;
    snprintf(why, n, "|d(p) - d(q)| = %.9g > |p - q| = %.9g, q = (%.9g, %.9g, %.9g)",
             fabs(dp - dq), gap, q.x, q.y, q.z);
    return 0;
}

KIND_TESTS(lipschitz, check_lipschitz, 300, "|d(p) - d(q)| <= |p - q|")

/* ---- spindle tori (r1 < r2, which the loader accepts) ---- */

/* Outside, the distance is exact; inside, the renderer's formula is a bound: the right
 * sign and never more than the exact depth, which is what marching from outside needs.
 * (The depth is exact only where the nearest point of the tube is on the ring's side.) */
static int check_spindle(const scene *s, const truth_obj *t, rng *r, dvec p, char *why,
                         size_t n)
{
    truth g = truth_at(t, p);
    double d = scene_object_distance(s, 0, dv_to_vec3(p));
    double tol = distance_tolerance(t, p, g.d);
    if (g.d >= 0) return check_exact(s, t, r, p, why, n);
    if (d <= tol && -d <= -g.d + tol) return 1;
    snprintf(why, n, "inside: distance %.9g, exact %.9g (a bound must lie in [exact, 0])", d,
             g.d);
    return 0;
}

Test(distance, spindle_torus_exact_outside_bound_inside)
{
    for_random_objects(KIND_TORUS, 150, check_spindle, "exact outside, a bound inside", 1);
}

/* ---- transforms: an object moved and rotated is the same object ---- */

Test(transform, rotated_and_moved_equals_unrotated_at_origin)
{
    rng r = rng_seeded(400);
    for (int k = KIND_SPHERE; k < KIND_COUNT; k++) {
        int fails = 0;
        char first[512] = "";
        for (int o = 0; o < 100; o++) {
            object_desc moved = random_object(&r, (shape_kind)k), home = moved;
            home.position = v3(0, 0, 0);
            home.rotation = v3(0, 0, 0);
            scene_desc dm, dh;
            scene *sm = build_scene(&dm, &moved, 1), *sh = build_scene(&dh, &home, 1);
            truth_obj t = truth_of(&moved);
            for (int i = 0; i < 40; i++) {
                vec3 pf = dv_to_vec3(random_point_near(&r, &t, i));
                dvec p = dv_of(pf), q = truth_to_object(&t, p);
                double a = scene_object_distance(sm, 0, pf);
                double b = scene_object_distance(sh, 0, dv_to_vec3(q));
                if (fabs(a - b) <= distance_tolerance(&t, p, a)) continue;
                if (!fails++)
                    snprintf(first, sizeof first,
                             "moved: %.9g at (%.9g, %.9g, %.9g); at the origin: %.9g at "
                             "(%.9g, %.9g, %.9g)", a, p.x, p.y, p.z, b, q.x, q.y, q.z);
            }
            free_scene(sm, &dm);
            free_scene(sh, &dh);
        }
        cr_assert(fails == 0, "%s: %d points differ; first: %s", kind_name((shape_kind)k),
                  fails, first);
    }
}

/* Objects a and b, alone in a scene each, have the same distances at 20 points near a. */
static void expect_same_distances(rng *r, object_desc a, object_desc b, const char *what)
{
    scene_desc da, db;
    scene *sa = build_scene(&da, &a, 1), *sb = build_scene(&db, &b, 1);
    truth_obj t = truth_of(&a);
    for (int i = 0; i < 20; i++) {
        vec3 p = dv_to_vec3(random_point_near(r, &t, i));
        real x = scene_object_distance(sa, 0, p), y = scene_object_distance(sb, 0, p);
        cr_assert(fabs(x - y) <= distance_tolerance(&t, dv_of(p), y),
                  "%s: %.9g, without: %.9g", what, x, y);
    }
    free_scene(sa, &da);
    free_scene(sb, &db);
}

Test(transform, plane_ignores_position_and_rotation)
{
    rng r = rng_seeded(410);
    for (int o = 0; o < 100; o++) {
        object_desc a = random_object(&r, KIND_PLANE), b = a;
        b.position = v3(0, 0, 0);
        b.rotation = v3(0, 0, 0);
        expect_same_distances(&r, a, b, "plane with position/rotation");
    }
}

Test(transform, sphere_ignores_rotation)
{
    rng r = rng_seeded(420);
    for (int o = 0; o < 100; o++) {
        object_desc a = random_object(&r, KIND_SPHERE), b = a;
        b.rotation = v3(0, 0, 0);
        expect_same_distances(&r, a, b, "rotated sphere");
    }
}

/* The loader accepts any finite angle; whole turns must not change an object, and an
 * angle near FLT_MAX must not turn into NaN. */
Test(transform, whole_turns_and_huge_angles)
{
    rng r = rng_seeded(430);
    const real huge[3] = {3e38f, -3.3e38f, 1e30f};
    for (int k = KIND_SPHERE; k < KIND_COUNT; k++) {
        for (int o = 0; o < 20; o++) {
            object_desc a = random_object(&r, (shape_kind)k), b = a, c = a;
            int turns = 1 + rng_int(&r, 5);
            b.rotation = v3(a.rotation.x + 360 * turns, a.rotation.y - 360 * turns,
                            a.rotation.z + 720);
            c.rotation = v3(huge[o % 3], huge[(o + 1) % 3], huge[(o + 2) % 3]);
            object_desc reduced = c;
            reduced.rotation = v3(fmod(c.rotation.x, 360), fmod(c.rotation.y, 360),
                                  fmod(c.rotation.z, 360));
            object_desc objs[4] = {a, b, c, reduced};
            scene_desc d;
            scene *s = build_scene(&d, objs, 4);
            truth_obj t = truth_of(&a);
            for (int i = 0; i < 20; i++) {
                vec3 p = dv_to_vec3(random_point_near(&r, &t, i));
                real da = scene_object_distance(s, 0, p), db = scene_object_distance(s, 1, p);
                real dc = scene_object_distance(s, 2, p), dr = scene_object_distance(s, 3, p);
                double tol = distance_tolerance(&t, dv_of(p), da);
                cr_assert(fabs(da - db) <= tol, "%s rotated by %d more turns: %.9g, not %.9g",
                          kind_name((shape_kind)k), turns, db, da);
                cr_assert(isfinite(dc) && fabs(dc - dr) <= tol,
                          "%s rotated by (%g, %g, %g) degrees: distance %.9g, and %.9g "
                          "after taking out whole turns", kind_name((shape_kind)k),
                          c.rotation.x, c.rotation.y, c.rotation.z, dc, dr);
            }
            free_scene(s, &d);
        }
    }
}

/* ---- scene_distance: the minimum over the objects and its index ---- */

/* A random scene of n objects of random kinds, spread like the benchmark scenes, with
 * a plane first in every other scene. */
static void random_scene_objects(rng *r, object_desc *objs, int n)
{
    int plane = rng_int(r, 2);
    for (int i = 0; i < n; i++)
        objs[i] = random_object(r, i == 0 && plane ? KIND_PLANE
                                                   : (shape_kind)(1 + rng_int(r, KIND_COUNT - 1)));
}

Test(scene_distance, minimum_and_argmin_over_random_scenes)
{
    rng r = rng_seeded(500);
    object_desc objs[41];
    real od[41];
    for (int sc = 0; sc < 150; sc++) {
        int n = 1 + rng_int(&r, 40);
        random_scene_objects(&r, objs, n);
        scene_desc d;
        scene *s = build_scene(&d, objs, n);
        cr_assert(s, "scene_build returned NULL for %d objects", n);
        for (int i = 0; i < 60; i++) {
            /* around the objects, and now and then far outside them */
            double spread = i % 10 == 0 ? 60 : 10;
            vec3 p = v3((real)rng_uniform(&r, -spread, spread),
                        (real)rng_uniform(&r, -spread / 2, spread / 2),
                        (real)rng_uniform(&r, 7.5 - spread, 7.5 + spread));
            int best = 0;
            for (int k = 0; k < n; k++) {
                od[k] = scene_object_distance(s, k, p);
                if (od[k] < od[best]) best = k;
            }
            int nearest = -2;
            real dist = scene_distance(s, p, &nearest);
            truth_obj t = truth_of(&objs[best]);
            double tol = distance_tolerance(&t, dv_of(p), od[best]);
            cr_assert(nearest >= 0 && nearest < n, "scene of %d: nearest = %d", n, nearest);
            cr_assert(fabs(dist - od[best]) <= tol,
                      "scene of %d at (%g, %g, %g): scene_distance %.9g, minimum over "
                      "objects %.9g (object %d)", n, p.x, p.y, p.z, dist, od[best], best);
            cr_assert(od[nearest] <= od[best] + tol,
                      "scene of %d at (%g, %g, %g): nearest = %d at %.9g, but object %d is "
                      "at %.9g", n, p.x, p.y, p.z, nearest, od[nearest], best, od[best]);
        }
        free_scene(s, &d);
    }
}

/* n objects far away, and copies of one object at the indices in `at`; near the copies
 * the nearest object must be the first copy. */
static void check_ties(const int *at, int copies, int n, uint64_t seed)
{
    rng r = rng_seeded(seed);
    object_desc objs[64];
    for (int trial = 0; trial < 40; trial++) {
        for (int i = 0; i < n; i++) {
            objs[i] = random_object(&r, (shape_kind)(1 + rng_int(&r, KIND_COUNT - 1)));
            objs[i].position.z += 200; /* out of the way */
        }
        object_desc copy = random_object(&r, (shape_kind)(1 + rng_int(&r, KIND_COUNT - 1)));
        for (int c = 0; c < copies; c++) objs[at[c]] = copy;
        scene_desc d;
        scene *s = build_scene(&d, objs, n);
        truth_obj t = truth_of(&copy);
        for (int i = 0; i < 50; i++) {
            vec3 p = dv_to_vec3(random_point_near(&r, &t, i));
            int nearest = -2;
            scene_distance(s, p, &nearest);
            cr_assert(nearest == at[0],
                      "%d objects, copies of one %s at indices %d..%d: nearest = %d, "
                      "expected the lowest index %d", n, kind_name(copy.kind), at[0],
                      at[copies - 1], nearest, at[0]);
        }
        free_scene(s, &d);
    }
}

Test(scene_distance, ties_go_to_the_lower_index)
{
    static const int first_two[] = {0, 1}, spread[] = {2, 10, 17}, late[] = {9, 33};
    static const int all9[] = {0, 1, 2, 3, 4, 5, 6, 7, 8};
    check_ties(first_two, 2, 2, 510);
    check_ties(spread, 3, 20, 511);  /* copies in different groups of eight */
    check_ties(late, 2, 37, 512);
    check_ties(all9, 9, 9, 513);     /* every object the same */
}

/* Exact ties between objects of different kinds (distances that are small integers in
 * float): a stage that searches kind by kind must still return the lower index. */
/* common/stage.h: between kinds, stage 1 gives a tie to the lower index, the stages
 * that group shapes by kind to the kind that comes first in shape_kind. Either way
 * the winner is one of the tied objects, and a fixed one. */
Test(scene_distance, ties_between_kinds_go_to_the_lower_index_or_the_first_kind)
{
    const dvec zero = dv(0, 0, 0);
    object_desc box = obj_base(KIND_BOX, zero, zero), oct = obj_base(KIND_OCTAHEDRON, zero, zero);
    object_desc sphere = obj_base(KIND_SPHERE, dv(4, 0, 0), zero);
    object_desc plane = obj_base(KIND_PLANE, zero, zero), high = obj_base(KIND_SPHERE,
                                                                         dv(0, 2, 0), zero);
    box.p.box.extents = v3(1, 1, 1);
    oct.p.octahedron.s = 1;
    sphere.p.sphere.radius = 1;
    high.p.sphere.radius = 1;
    plane.p.plane.normal = v3(0, 1, 0);
    plane.p.plane.displacement = -1;
    const struct {
        object_desc a, b;
        vec3 p;
    } cases[] = {{box, sphere, {2, 0, 0}}, {oct, sphere, {2, 0, 0}}, {high, plane, {0, 0, 0}},
                 {sphere, box, {2, 0, 0}}, {plane, high, {0, 0, 0}}};
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        object_desc objs[2] = {cases[i].a, cases[i].b};
        scene_desc d;
        scene *s = build_scene(&d, objs, 2);
        real a = scene_object_distance(s, 0, cases[i].p);
        real b = scene_object_distance(s, 1, cases[i].p);
        int nearest = -2;
        real m = scene_distance(s, cases[i].p, &nearest);
        free_scene(s, &d);
        cr_assert(a == 1 && b == 1, "distances %.9g and %.9g, expected exactly 1 and 1 "
                  "(see the distance tests)", a, b);
        int first_kind = objs[1].kind < objs[0].kind ? 1 : 0;
        cr_assert(m == 1 && (nearest == 0 || nearest == first_kind),
                  "a %s (index 0) and a %s (index 1) both at distance 1: scene_distance %.9g, "
                  "nearest %d, expected 1 and index 0 or %d", kind_name(objs[0].kind),
                  kind_name(objs[1].kind), m, nearest, first_kind);
    }
}

Test(scene_distance, single_object_is_its_own_minimum)
{
    rng r = rng_seeded(520);
    for (int k = 0; k < KIND_COUNT; k++) {
        object_desc o = random_object(&r, (shape_kind)k);
        scene_desc d;
        scene *s = build_scene(&d, &o, 1);
        truth_obj t = truth_of(&o);
        for (int i = 0; i < 100; i++) {
            vec3 p = dv_to_vec3(random_point_near(&r, &t, i));
            int nearest = -2;
            real a = scene_distance(s, p, &nearest), b = scene_object_distance(s, 0, p);
            cr_assert(nearest == 0, "%s alone: nearest = %d", kind_name(o.kind), nearest);
            cr_assert(fabs(a - b) <= distance_tolerance(&t, dv_of(p), b),
                      "%s alone: scene_distance %.9g, scene_object_distance %.9g",
                      kind_name(o.kind), a, b);
        }
        free_scene(s, &d);
    }
}

Test(scene_distance, empty_scene_has_no_nearest_object)
{
    scene_desc d;
    scene *s = build_scene(&d, NULL, 0);
    cr_assert(s, "scene_build returned NULL for an empty scene");
    int nearest = 7;
    real dist = scene_distance(s, v3(1, 2, 3), &nearest);
    free_scene(s, &d);
    cr_assert(nearest == -1, "empty scene: nearest = %d, expected -1", nearest);
    cr_assert(dist >= MAX_DISTANCE, "empty scene: distance %g, expected at least MAX_DISTANCE "
              "(nothing to hit)", dist);
}

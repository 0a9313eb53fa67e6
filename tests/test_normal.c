/* test_normal.c: scene_normal against the gradient of the exact distance.
 *
 * Points lie just outside the surface, where a march stops: at a distance log-uniform
 * in [1e-4, 2e-2] along the outward normal of a random surface point (a hit at t = 15
 * is up to HIT_EPS * t = 0.015 away). Points whose closest surface point lies within
 * EDGE_MARGIN of an edge, rim, apex or crease are left out: there the gradient turns
 * within a few central-difference steps (NORMAL_DELTA = 1e-4) and no one normal is
 * right.
 *
 * Tolerance: ANGLE_TOL_DEG. The stage 1 normals are central differences of float
 * distances: each distance carries a rounding error of about FLT_EPSILON * S (S ~ 20 to
 * 40 for these points, testlib.h), i.e. ~3e-6, and dividing the difference of two by
 * 2 * NORMAL_DELTA makes ~1.5e-2 of a unit gradient per component at worst, under a
 * degree in angle (the measured worst case is 0.85 degrees). 3 degrees leaves room for
 * other orders of operations and fails any normal from the wrong formula or the wrong
 * object, which is off by tens of degrees. */
#include <criterion/criterion.h>
#include <stdio.h>

#include "testlib.h"

#define ANGLE_TOL_DEG 3.0
#define EDGE_MARGIN 0.01
#define UNIT_TOL 1e-5 /* |n| - 1: a normalisation in float */

enum { OBJECTS = 300, POINTS = 40, MIN_CHECKED = 1000 };

static void check_normals(shape_kind kind, uint64_t seed)
{
    rng r = rng_seeded(seed);
    int checked = 0, fails = 0;
    double worst = 0;
    char first[512] = "";
    for (int o = 0; o < OBJECTS; o++) {
        object_desc od = random_object(&r, kind);
        scene_desc d;
        scene *s = build_scene(&d, &od, 1);
        cr_assert(s, "scene_build returned NULL");
        truth_obj t = truth_of(&od);
        for (int i = 0; i < POINTS; i++) {
            truth at = truth_at(&t, random_point_near(&r, &t, i));
            double lift = exp(rng_uniform(&r, log(1e-4), log(2e-2)));
            vec3 pf = dv_to_vec3(dv_add(at.closest, dv_scale(at.grad, lift)));
            truth g = truth_at(&t, dv_of(pf));
            if (g.edge < EDGE_MARGIN || g.d <= 0) continue;
            vec3 n = scene_normal(s, 0, pf);
            dvec nd = dv_of(n);
            double len = dv_len(nd);
            double c = len > 0 ? dv_dot(nd, g.grad) / len : -1;
            double angle = acos(c > 1 ? 1 : c < -1 ? -1 : c) * (180 / 3.14159265358979);
            checked++;
            if (angle > worst) worst = angle;
            if (angle <= ANGLE_TOL_DEG && fabs(len - 1) <= UNIT_TOL) continue;
            if (fails++ == 0)
                snprintf(first, sizeof first,
                         "at (%.9g, %.9g, %.9g), %.3g outside: normal (%.6f, %.6f, %.6f) "
                         "(length %.7f), exact (%.6f, %.6f, %.6f), %.2f degrees apart",
                         pf.x, pf.y, pf.z, g.d, n.x, n.y, n.z, len, g.grad.x, g.grad.y,
                         g.grad.z, angle);
        }
        free_scene(s, &d);
    }
    cr_assert(checked >= MIN_CHECKED, "%s: only %d points away from edges (want %d)",
              shape_kind_names[kind], checked, MIN_CHECKED);
    cr_assert(fails == 0,
              "%s: %d of %d normals more than %.1f degrees off or not unit (worst %.2f); "
              "first %s", shape_kind_names[kind], fails, checked, ANGLE_TOL_DEG, worst,
              first);
}

Test(normal, plane) { check_normals(KIND_PLANE, 600); }
Test(normal, sphere) { check_normals(KIND_SPHERE, 601); }
Test(normal, box) { check_normals(KIND_BOX, 602); }
Test(normal, torus) { check_normals(KIND_TORUS, 603); }
Test(normal, cone) { check_normals(KIND_CONE, 604); }
Test(normal, octahedron) { check_normals(KIND_OCTAHEDRON, 605); }

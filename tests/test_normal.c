/* test_normal.c: scene_normal against the gradient of the exact distance.
 *
 * Points lie just outside the surface, where a march stops: at a distance log-uniform
 * in [1e-4, 2e-2] along the outward normal of a random surface point (a hit at t = 15
 * is up to HIT_EPS * t = 0.015 away), seen from an eye at the origin (t = |p|). Points
 * whose closest surface point lies within EDGE_MARGIN of an edge, rim, apex or crease
 * are left out: there the gradient turns within a few central-difference steps
 * (h = NORMAL_DELTA * t, 6e-4 to 1.2e-3 here) and no one normal is right.
 *
 * Tolerance: ANGLE_TOL_DEG. The stage 1 normals are central differences of float
 * distances: each distance carries a rounding error of about FLT_EPSILON * S (S ~ 20 to
 * 40 for these points, testlib.h), i.e. ~3e-6, and dividing the difference of two by
 * 2h makes ~2.5e-3 of a unit gradient per component, a fraction of a degree (the
 * measured worst case is 0.6 degrees, and 1.7 on cones near their rims, which the
 * difference step reaches). 3 degrees leaves room for other orders of operations and
 * fails any normal from the wrong formula or the wrong object, off by tens of degrees.
 *
 * The same objects and points scaled by 1e-3 and 1e3 about the origin (sizes, positions,
 * lifts, margins and t alike) must pass the same test: a step relative to t scales with
 * the scene, where a fixed step (1e-4 world units) blurs a 1e-3 scene's normals across
 * whole objects. */
#include <criterion/criterion.h>
#include <stdio.h>

#include "testlib.h"

#define ANGLE_TOL_DEG 3.0
#define EDGE_MARGIN 0.01
#define UNIT_TOL 1e-5 /* |n| - 1: a normalisation in float */

enum { OBJECTS = 300, POINTS = 40, MIN_CHECKED = 1000 };

/* The object scaled about the origin by k: its position and every size (a plane's
 * displacement) times k; rotations and a plane's normal stay. */
static object_desc scaled(object_desc o, double k)
{
    o.position = dv_to_vec3(dv_scale(dv_of(o.position), k));
    switch (o.kind) {
    case KIND_PLANE: o.p.plane.displacement = (real)(o.p.plane.displacement * k); break;
    case KIND_SPHERE: o.p.sphere.radius = (real)(o.p.sphere.radius * k); break;
    case KIND_BOX: o.p.box.extents = dv_to_vec3(dv_scale(dv_of(o.p.box.extents), k)); break;
    case KIND_TORUS:
        o.p.torus.r1 = (real)(o.p.torus.r1 * k);
        o.p.torus.r2 = (real)(o.p.torus.r2 * k);
        break;
    case KIND_CONE:
        o.p.cone.r1 = (real)(o.p.cone.r1 * k);
        o.p.cone.r2 = (real)(o.p.cone.r2 * k);
        o.p.cone.h = (real)(o.p.cone.h * k);
        break;
    case KIND_OCTAHEDRON: o.p.octahedron.s = (real)(o.p.octahedron.s * k); break;
    default: break;
    }
    return o;
}

static void check_normals(shape_kind kind, uint64_t seed, double k)
{
    rng r = rng_seeded(seed);
    int checked = 0, fails = 0;
    double worst = 0;
    char first[512] = "";
    for (int o = 0; o < OBJECTS; o++) {
        /* the points are drawn on the unscaled object (unit), then scaled with it */
        object_desc unit = random_object(&r, kind), od = scaled(unit, k);
        scene_desc d;
        scene *s = build_scene(&d, &od, 1);
        cr_assert(s, "scene_build returned NULL");
        truth_obj t1 = truth_of(&unit), t = truth_of(&od);
        for (int i = 0; i < POINTS; i++) {
            truth at = truth_at(&t1, random_point_near(&r, &t1, i));
            double lift = exp(rng_uniform(&r, log(1e-4), log(2e-2)));
            dvec p1 = dv_add(at.closest, dv_scale(at.grad, lift));
            vec3 pf = dv_to_vec3(dv_scale(p1, k));
            truth g = truth_at(&t, dv_of(pf));
            if (g.edge < EDGE_MARGIN * k || g.d <= 0) continue;
            vec3 n = scene_normal(s, 0, pf, (real)dv_len(dv_of(pf)));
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
    cr_assert(checked >= MIN_CHECKED, "%s at scale %g: only %d points away from edges "
              "(want %d)", shape_kind_names[kind], k, checked, MIN_CHECKED);
    cr_assert(fails == 0,
              "%s at scale %g: %d of %d normals more than %.1f degrees off or not unit "
              "(worst %.2f); first %s", shape_kind_names[kind], k, fails, checked,
              ANGLE_TOL_DEG, worst, first);
}

Test(normal, plane) { check_normals(KIND_PLANE, 600, 1); }
Test(normal, sphere) { check_normals(KIND_SPHERE, 601, 1); }
Test(normal, box) { check_normals(KIND_BOX, 602, 1); }
Test(normal, torus) { check_normals(KIND_TORUS, 603, 1); }
Test(normal, cone) { check_normals(KIND_CONE, 604, 1); }
Test(normal, octahedron) { check_normals(KIND_OCTAHEDRON, 605, 1); }

Test(normal, plane_scaled_1e_3) { check_normals(KIND_PLANE, 600, 1e-3); }
Test(normal, sphere_scaled_1e_3) { check_normals(KIND_SPHERE, 601, 1e-3); }
Test(normal, box_scaled_1e_3) { check_normals(KIND_BOX, 602, 1e-3); }
Test(normal, torus_scaled_1e_3) { check_normals(KIND_TORUS, 603, 1e-3); }
Test(normal, cone_scaled_1e_3) { check_normals(KIND_CONE, 604, 1e-3); }
Test(normal, octahedron_scaled_1e_3) { check_normals(KIND_OCTAHEDRON, 605, 1e-3); }
Test(normal, plane_scaled_1e3) { check_normals(KIND_PLANE, 600, 1e3); }
Test(normal, sphere_scaled_1e3) { check_normals(KIND_SPHERE, 601, 1e3); }
Test(normal, box_scaled_1e3) { check_normals(KIND_BOX, 602, 1e3); }
Test(normal, torus_scaled_1e3) { check_normals(KIND_TORUS, 603, 1e3); }
Test(normal, cone_scaled_1e3) { check_normals(KIND_CONE, 604, 1e3); }
Test(normal, octahedron_scaled_1e3) { check_normals(KIND_OCTAHEDRON, 605, 1e3); }

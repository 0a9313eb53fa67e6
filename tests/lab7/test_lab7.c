/* Lab 7, culling: what a tile skips is never needed, and the bound tests fall.
 *
 * The reach tests march the ground truth (testlib.h, double precision) along the rays of
 * random tiles of random cameras: a shape left out of a tile's reach must stay farther
 * than the reach from every one of its rays. The march steps by f / (1 + b), where f(t)
 * = distance - (a + b t) has slope at most 1 + b, so it never steps over a point where
 * f <= 0: the check is exact, not a sampling. */
#include "labtest.h"
#include "cull.h" /* the stage's tile culling */
#include "params.h"

enum { FOLLOW_CAP = 200000 }; /* steps of one certifying march */

/* The smallest f(t) = truth distance - (a + b t) of a shape along p + t dir, t in
 * [t0, t1]: marched with steps f / (1 + b), stopping (and returning f) at f <= 0. */
static double least_gap(const truth_obj *obj, dvec p, dvec dir, double t0, double t1,
                        double a, double b, int *steps)
{
    double least = INFINITY, t = t0;
    for (*steps = 0; t <= t1 && *steps < FOLLOW_CAP; ++*steps) {
        double f = truth_at(obj, dv_add(p, dv_scale(dir, t))).d - (a + b * t);
        if (f < least) least = f;
        if (f <= 0) return f;
        t += f / (1 + b) + 1e-12;
    }
    return *steps < FOLLOW_CAP ? least : -INFINITY; /* not certified: counts as a failure */
}

static int in_reach(const tile_shapes *t, int id)
{
    for (int i = 0; i < t->reaches; i++)
        if (t->shape[t->reach[i]]->id == id) return 1;
    return 0;
}

static const shape_kind KINDS_AND_PLANE[] = {KIND_PLANE, KIND_SPHERE, KIND_BOX, KIND_TORUS,
                                             KIND_CONE, KIND_OCTAHEDRON};

/* A random camera about the objects of random_object(), looking at them or not. */
static camera_desc random_camera(rng *r)
{
    camera_desc c;
    c.fov = (real)rng_uniform(r, 10, 100);
    c.position = v3((real)rng_uniform(r, -6, 6), (real)rng_uniform(r, -3, 3),
                    (real)rng_uniform(r, -15, 5));
    c.rotation = v3((real)rng_uniform(r, -40, 40), (real)rng_uniform(r, -60, 60),
                    (real)rng_uniform(r, 0, 360));
    return c;
}

/* A sphere on the edge of a ray's reach: its surface `gap` times the reach at t from the
 * point at t of the ray p + t dir, to the side; gap < 0 puts it within reach. */
static object_desc sphere_at_the_edge(rng *r, dvec p, dvec dir, double t, reach rc,
                                      double gap)
{
    dvec side = dv_unit(dv_cross(dir, rng_direction(r)));
    double radius = rng_uniform(r, 0.05, 1), reach_t = rc.a + rc.b * t;
    dvec centre = dv_add(dv_add(p, dv_scale(dir, t)), dv_scale(side, radius + reach_t *
                                                                           (1 + gap)));
    object_desc o = obj_base(KIND_SPHERE, centre, dv(0, 0, 0));
    o.p.sphere.radius = (real)radius;
    return o;
}

/* Objects: `count` random ones, the plane first, then `edge` spheres on the edge of the
 * reach of the rays from p_i to p_i + dir_i (one ray each, chosen by the caller). */
static scene *scene_with_edges(scene_desc *d, rng *r, int count, const dvec *p,
                               const dvec *dir, const double *length, int edge, reach rc)
{
    object_desc objs[128];
    int n = 0;
    for (int i = 0; i < count; i++) objs[n++] = random_object(r, KINDS_AND_PLANE[i % 6]);
    for (int i = 0; i < edge && n < 128; i++) {
        double t = rng_uniform(r, 0.05, 1) * length[i];
        objs[n++] = sphere_at_the_edge(r, p[i], dir[i], t, rc, rng_uniform(r, -0.5, 0.5));
    }
    return build_scene(d, objs, n);
}

/* A shape left out of a tile's reach comes within the hit threshold of none of the
 * tile's primary rays, at any t up to MAX_DISTANCE. Half the spheres are placed on the
 * edge of the reach of the tile's corner rays, inside or outside. */
Test(lab7, culled_shapes_never_come_within_the_hit_threshold_of_a_primary_ray)
{
    const reach rc = hit_reach();
    long culled = 0, close_calls = 0, kept = 0, tiles = 0, total = 0;
    for (int n = 0; n < 400; n++, tiles++) {
        rng r = rng_seeded(7000 + (uint64_t)n);
        camera_desc cd = random_camera(&r);
        int width = 1 + rng_int(&r, 120), height = 1 + rng_int(&r, 80);
        camera cam = camera_make(&cd, width, height);
        int x0 = rng_int(&r, width), y0 = rng_int(&r, height);
        int x1 = x0 + 1 + rng_int(&r, TILE), y1 = y0 + 1 + rng_int(&r, TILE);
        x1 = x1 < width ? x1 : width, y1 = y1 < height ? y1 : height;
        enum { EDGE = 24 };
        dvec p[EDGE], dir[EDGE];
        double length[EDGE];
        for (int i = 0; i < EDGE; i++) {
            ray ry = camera_ray(&cam, i & 1 ? x1 - 1 : x0, i & 2 ? y1 - 1 : y0);
            p[i] = dv_of(ry.origin), dir[i] = dv_of(ry.dir), length[i] = 40;
        }
        scene_desc d;
        scene *s = scene_with_edges(&d, &r, 24, p, dir, length, EDGE, rc);
        tile_shapes t;
        cr_assert(s && tile_shapes_init(&t, s) == 0, "out of memory");
        ray_cone cone = primary_cone(&cam, x0, y0, x1, y1);
        cr_assert_eq(cull(s, &cone, rc, &t), 0, "out of memory");
        kept += t.reaches, total += d.object_count;
        for (int i = 0; i < d.object_count; i++) {
            if (in_reach(&t, i)) continue;
            truth_obj obj = truth_of(&d.objects[i]);
            double least = INFINITY;
            for (int py = y0; py < y1; py++) {
                for (int px = x0; px < x1; px++) {
                    ray ry = camera_ray(&cam, px, py);
                    int steps;
                    double g = least_gap(&obj, dv_of(ry.origin), dv_of(ry.dir), 0,
                                         MAX_DISTANCE, rc.a, rc.b, &steps);
                    cr_assert_gt(g, 0, "case %d, tile [%d, %d) x [%d, %d): object %d (%s) "
                                 "was culled, but pixel (%d, %d)'s ray comes within the hit "
                                 "threshold of it (%s)", n, x0, x1, y0, y1, i,
                                 shape_kind_names[obj.kind], px, py,
                                 steps < FOLLOW_CAP ? "gap <= 0" : "not certified");
                    if (g < least) least = g;
                }
            }
            culled++;
            close_calls += least < 0.02; /* the test probes the edge */
        }
        tile_shapes_free(&t);
        free_scene(s, &d);
    }
    cr_log_info("%ld tiles: %ld shapes culled (%ld within 0.02 of a ray's reach), %.1f%% "
                "kept", tiles, culled, close_calls, 100.0 * kept / total);
    cr_expect_gt(close_calls, 50, "few culled shapes came near a ray: the test proves little");
    cr_expect_gt(culled, total / 4, "a tile culls %ld of %ld shapes: it skips almost nothing",
                 culled, total);
}

/* A shape left out of a tile's shadow reach never blocks (the hit threshold) or darkens
 * (t / SHADOW_K) a shadow ray from a point of the ball towards the light. Half the
 * spheres are placed on the edge of the reach of rays from the ball's surface. */
Test(lab7, culled_shapes_never_darken_a_shadow_ray)
{
    const reach rc = shadow_reach();
    long culled = 0, close_calls = 0, total = 0;
    for (int n = 0; n < 400; n++) {
        rng r = rng_seeded(8000 + (uint64_t)n);
        dvec centre = dv_of(random_scene_point(&r));
        double radius = n % 4 == 0 ? 0 : rng_uniform(&r, 0, 3);
        /* the light: high above, near, or anywhere (inside a shape, sometimes) */
        dvec light = n % 3 == 0 ? dv(rng_uniform(&r, -20, 20), 100, rng_uniform(&r, -20, 20))
                     : n % 3 == 1 ? dv_add(centre, dv_scale(rng_direction(&r), 2 + radius))
                                  : dv_of(random_scene_point(&r));
        enum { EDGE = 24 };
        dvec p[EDGE], dir[EDGE];
        double length[EDGE];
        for (int i = 0; i < EDGE; i++) {
            p[i] = dv_add(centre, dv_scale(rng_direction(&r), radius));
            dvec to_light = dv_sub(light, p[i]);
            length[i] = dv_len(to_light), dir[i] = dv_unit(to_light);
        }
        scene_desc d;
        scene *s = scene_with_edges(&d, &r, 24, p, dir, length, EDGE, rc);
        tile_shapes t;
        cr_assert(s && tile_shapes_init(&t, s) == 0, "out of memory");
        ray_cone cone = shadow_cone(dv_to_vec3(centre), (real)radius, dv_to_vec3(light));
        cr_assert_eq(cull(s, &cone, rc, &t), 0, "out of memory");
        total += d.object_count;
        for (int i = 0; i < d.object_count; i++) {
            if (in_reach(&t, i)) continue;
            truth_obj obj = truth_of(&d.objects[i]);
            double least = INFINITY;
            for (int k = 0; k < 2 * EDGE; k++) {
                /* the edge rays' starts, and points in the ball and on its surface */
                dvec e = rng_direction(&r);
                dvec q = k < EDGE ? p[k] : dv_add(centre, dv_scale(e, k % 2 ? radius : radius *
                                                  cbrt(rng_uniform(&r, 0, 1))));
                dvec to_light = dv_sub(light, q);
                double l = dv_len(to_light);
                if (!(l > 0)) continue;
                int steps;
                double g = least_gap(&obj, q, dv_scale(to_light, 1 / l), 0, l, rc.a, rc.b,
                                     &steps);
                cr_assert_gt(g, 0, "case %d: object %d (%s) was culled, but a shadow ray from "
                             "(%g, %g, %g) comes within its reach (%s)", n, i,
                             shape_kind_names[obj.kind], q.x, q.y, q.z,
                             steps < FOLLOW_CAP ? "gap <= 0" : "not certified");
                if (g < least) least = g;
            }
            culled++;
            close_calls += least < 0.05;
        }
        tile_shapes_free(&t);
        free_scene(s, &d);
    }
    cr_log_info("%ld of %ld shapes culled (%ld within 0.05 of a shadow ray's reach)", culled,
                total, close_calls);
    cr_expect_gt(close_calls, 100, "few culled shapes came near a ray: the test proves little");
    cr_expect_gt(culled, total / 4, "shadow culling skips almost nothing");
}

/* The slice lists are exact: at random points of random tiles' rays, the nearest
 * distance of a slice's list is the nearest distance of the whole scene. */
Test(lab7, slice_lists_hold_the_nearest_shape)
{
    long points = 0;
    for (int n = 0; n < 20; n++) {
        scene_desc d;
        scene *s = random_scene(&d, 900 + (uint64_t)n, 60, KINDS_AND_PLANE, 6);
        tile_shapes t;
        cr_assert(s && tile_shapes_init(&t, s) == 0, "out of memory");
        rng r = rng_seeded(9000 + (uint64_t)n);
        camera_desc cd = random_camera(&r);
        int width = 16 + rng_int(&r, 100), height = 16 + rng_int(&r, 60);
        camera cam = camera_make(&cd, width, height);
        for (int k = 0; k < 6; k++) {
            int x0 = rng_int(&r, width - TILE + 1), y0 = rng_int(&r, height - TILE + 1);
            ray_cone cone = primary_cone(&cam, x0, y0, x0 + TILE, y0 + TILE);
            cr_assert_eq(cull(s, &cone, hit_reach(), &t), 0, "out of memory");
            for (int j = 0; j < 60 && t.slices > 0; j++, points++) {
                ray ry = camera_ray(&cam, x0 + rng_int(&r, TILE), y0 + rng_int(&r, TILE));
                real at = (real)rng_uniform(&r, 0, t.slices * t.slice);
                vec3 p = v3_madd(ry.origin, ry.dir, at);
                int nearest, slice = (int)(at / t.slice);
                slice = slice < t.slices ? slice : t.slices - 1;
                real want = scene_distance(s, p, &nearest), got = INFINITY;
                for (int e = t.first[slice * KIND_COUNT]; e < t.first[(slice + 1) * KIND_COUNT];
                     e++)
                    got = real_min(got, scene_object_distance(s, t.shape[t.index[e]]->id, p));
                cr_assert_eq(got, want, "scene %d, tile at (%d, %d), t = %g in slice %d: the "
                             "slice's list has %g nearest, the scene %g (object %d)", n, x0,
                             y0, at, slice, got, want, nearest);
            }
        }
        tile_shapes_free(&t);
        free_scene(s, &d);
    }
    cr_expect_gt(points, 3000, "only %ld points were tested", points);
}

/* Stage 6 tests every block of eight shapes of every kind at every step: 8 x the blocks,
 * per step. Culling tests the shapes near the tile, one for eight rays at a time. */
Test(lab7, bound_tests_per_step_fall_by_80_percent)
{
    const char *path = "scenes/mixed_90.json";
    char err[512];
    scene_desc d;
    cr_assert_eq(scene_load(path, &d, err, sizeof err), 0, "%s", err);
    int count[KIND_COUNT] = {0}, blocks = 0;
    for (int i = 0; i < d.object_count; i++) count[d.objects[i].kind]++;
    for (int k = 0; k < KIND_COUNT; k++) blocks += (count[k] + 7) / 8;
    scene_desc_free(&d);
    work_counts w = render_counts(path, 640, 360);
    double per_step = w.bound / w.steps, stage6 = 8.0 * blocks;
    cr_expect_leq(per_step, 0.2 * stage6, "%.1f bound tests per step, stage 6 takes %.0f: "
                  "search only the shapes near a tile's rays", per_step, stage6);
    cr_log_info("%.1f bound tests per step (stage 6: %.0f), %.2f exact evaluations", per_step,
                stage6, w.exact / w.steps);
}

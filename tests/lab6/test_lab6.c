/* Lab 6, AVX2, in three milestones, each a suite the grader scores on its own
 * (grader/tolerances.toml, [[labs.6.milestones]]):
 * - lab6_layout: the data in blocks of eight and the vector distances;
 * - lab6_search: the search eight lanes at a time, padding included;
 * - lab6_lanes: the lanes' minimum and the order of the shapes: neighbours share a block,
 *   and ties still go to the lowest file index.
 * The counters are read per lane, as the lab's README asks them to be kept. */
#include <float.h>

#include "marchtest.h"
#include "sdf.h"
#include "sdf8.h" /* the stage's vector distance functions */

/* Lane agreement: FMA contraction and the order of additions may differ from the
 * scalar code, so lanes may differ by a few units in the last place of the largest
 * magnitude involved (the point's coordinates and the shape's size). */
#define LANE_ULPS 16

static float lane(f8 v, int i)
{
    float out[8];
    _mm256_storeu_ps(out, v);
    return out[i];
}

static f8 f8_from(const float *v) { return _mm256_loadu_ps(v); }

static void reset_counters(void)
{
    memset(count_flops, 0, sizeof count_flops);
    memset(count_work, 0, sizeof count_work);
}

/* The lanes a kind of n shapes fills: whole vectors of eight. */
static int padded(int n) { return (n + 7) / 8 * 8; }

/* ---- milestone 1: the layout and the vector distances ---- */

Test(lab6_layout, vector_lanes_equal_the_scalar_distances)
{
    rng r = rng_seeded(6);
    double worst_ulps = 0;
    for (int kind = KIND_PLANE; kind < KIND_COUNT; kind++) {
        for (int n = 0; n < 2000; n++) {
            float x[8], y[8], z[8], a[8], b[8], c[8], e[8];
            object_desc objs[8];
            for (int l = 0; l < 8; l++) {
                objs[l] = random_object(&r, (shape_kind)kind);
                shape_params *p = &objs[l].p;
                x[l] = (float)rng_uniform(&r, -3, 3), y[l] = (float)rng_uniform(&r, -3, 3);
                z[l] = (float)rng_uniform(&r, -3, 3);
                a[l] = kind == KIND_PLANE ? p->plane.normal.x : kind == KIND_SPHERE
                       ? p->sphere.radius : kind == KIND_BOX ? p->box.extents.x
                       : kind == KIND_TORUS ? p->torus.r1 : kind == KIND_CONE ? p->cone.r1
                       : p->octahedron.s;
                b[l] = kind == KIND_PLANE ? p->plane.normal.y : kind == KIND_BOX
                       ? p->box.extents.y : kind == KIND_TORUS ? p->torus.r2
                       : kind == KIND_CONE ? p->cone.r2 : 0;
                c[l] = kind == KIND_PLANE ? p->plane.normal.z : kind == KIND_BOX
                       ? p->box.extents.z : kind == KIND_CONE ? p->cone.h : 0;
                e[l] = kind == KIND_PLANE ? p->plane.displacement : 0;
            }
            f8 X = f8_from(x), Y = f8_from(y), Z = f8_from(z), A = f8_from(a), B = f8_from(b);
            f8 C = f8_from(c), E = f8_from(e), got;
            switch (kind) {
            case KIND_PLANE: got = sd8_plane(X, Y, Z, A, B, C, E); break;
            case KIND_SPHERE: got = sd8_sphere(X, Y, Z, A); break;
            case KIND_BOX: got = sd8_box(X, Y, Z, A, B, C); break;
            case KIND_TORUS: got = sd8_torus(X, Y, Z, A, B); break;
            case KIND_CONE: got = sd8_cone(X, Y, Z, A, B, C); break;
            default: got = sd8_octahedron(X, Y, Z, A); break;
            }
            for (int l = 0; l < 8; l++) {
                vec3 p = v3(x[l], y[l], z[l]);
                float want = kind == KIND_PLANE ? sd_plane(p, v3(a[l], b[l], c[l]), e[l])
                             : kind == KIND_SPHERE ? sd_sphere(p, a[l])
                             : kind == KIND_BOX ? sd_box(p, v3(a[l], b[l], c[l]))
                             : kind == KIND_TORUS ? sd_torus(p, a[l], b[l])
                             : kind == KIND_CONE ? sd_cone(p, a[l], b[l], c[l])
                             : sd_octahedron(p, a[l]);
                float scale = fmaxf(1, fmaxf(fmaxf(fabsf(x[l]), fabsf(y[l])), fabsf(z[l])));
                scale = fmaxf(scale, fmaxf(fabsf(a[l]), fmaxf(fabsf(b[l]), fabsf(c[l]))));
                double ulps = fabs((double)lane(got, l) - want) / (scale * FLT_EPSILON);
                if (ulps > worst_ulps) worst_ulps = ulps;
                cr_assert_leq(ulps, LANE_ULPS, "%s lane %d at (%g, %g, %g): vector %.9g, "
                              "scalar %.9g (%.1f ulps)", shape_kind_names[kind], l, x[l],
                              y[l], z[l], lane(got, l), want, ulps);
            }
        }
    }
    cr_log_info("worst lane difference: %.2f ulps of the largest magnitude", worst_ulps);
}

/* A ray's direction goes into every shape's space eight shapes at a time: one product
 * counted per lane, padding lanes included (9 shapes of a kind fill two vectors). */
Test(lab6_layout, rays_are_transformed_eight_shapes_at_a_time)
{
    static const shape_kind bounded[] = {KIND_SPHERE, KIND_BOX, KIND_TORUS, KIND_CONE,
                                         KIND_OCTAHEDRON};
    scene_desc d;
    scene *s = random_scene(&d, 61, 45, bounded, 5); /* 9 of each kind */
    object_rays rays;
    cr_assert_eq(object_rays_init(&rays, s), 0);
    object_rays_set_origin(&rays, s, v3(0, 0, 0));
    reset_counters();
    object_rays_set_dir(&rays, s, v3(0, 0, 1));
    double mvm = (double)count_work[WORK_MVM];
    object_rays_free(&rays);
    free_scene(s, &d);
    cr_expect(mvm >= 5 * padded(9) && (uint64_t)mvm % 8 == 0, "one object_rays_set_dir "
              "counted %.0f matrix-vector products for 5 kinds of 9 shapes; a vector "
              "transform of eight lanes counts 8 (WORK(WORK_MVM, 8)), and each kind fills "
              "whole vectors: %d lanes (the scalar starter counts 45)", mvm, 5 * padded(9));
}

/* ---- milestone 2: the vector search ---- */

/* Every block of eight gets its bound test at every step, padding lanes and all: mixed_50
 * holds 10 shapes of each bounded kind, 16 lanes each. */
Test(lab6_search, every_block_is_bound_tested_at_every_step)
{
    work_counts w = render_counts("scenes/mixed_50.json", 48, 27);
    double per_step = w.bound / w.steps;
    cr_expect_geq(per_step, 5 * padded(10), "%.1f bound tests per step (counted per lane: "
                  "WORK(WORK_BOUND, 8) per block); 5 kinds of 10 shapes fill %d lanes (the "
                  "scalar starter: 50 per step)", per_step, 5 * padded(10));
}

/* Nine shapes of a kind fill one vector and one lane of the next: the padding lanes
 * must never be nearest and the ninth shape must be found. */
Test(lab6_search, padding_lanes_never_win_and_the_tail_shape_counts)
{
    for (int kind = KIND_SPHERE; kind < KIND_COUNT; kind++) {
        const shape_kind k = (shape_kind)kind;
        scene_desc d;
        scene *s = random_scene(&d, 60 + (uint64_t)kind, 9, &k, 1);
        rng r = rng_seeded(66);
        int ninth_nearest = 0;
        for (int i = 0; i < 3000; i++) {
            vec3 p = random_scene_point(&r);
            int got_id, want_id;
            real got = scene_distance(s, p, &got_id);
            real want = brute_force_distance(s, d.object_count, p, &want_id);
            cr_assert(got_id >= 0 && got_id < 9, "%s: nearest object %d is not a real one",
                      shape_kind_names[kind], got_id);
            cr_assert_leq(fabsf(got - want), 1e-4f * (1 + fabsf(want)),
                          "%s at (%g, %g, %g): %.7g, full evaluation %.7g",
                          shape_kind_names[kind], p.x, p.y, p.z, got, want);
            ninth_nearest += want_id == 8;
        }
        cr_expect_gt(ninth_nearest, 0, "%s: the ninth object was never the nearest; the test "
                     "proves nothing", shape_kind_names[kind]);
        free_scene(s, &d);
    }
}

Test(lab6_search, the_vector_march_hits_what_a_world_space_march_hits)
{
    expect_march_hits_the_world_space_march(6, 60, 400);
}

/* ---- milestone 3: the lanes' minimum and the order of the shapes ---- */

/* 8 rings of 8 small spheres, the rings 20 apart along x, and a plane behind them (file
 * index 64). `interleaved` lists the spheres ring 0, 1, ..., 7, 0, 1, ... (every run of
 * eight in the file holds one sphere of every ring), otherwise ring by ring. */
#define RING_X(c) (-70.0 + 20.0 * (c))

static scene *rings(scene_desc *d, int interleaved)
{
    object_desc objs[65];
    for (int i = 0; i < 64; i++) {
        int ring = interleaved ? i % 8 : i / 8, k = interleaved ? i / 8 : i % 8;
        double a = k * 0.785398163397448;  /* 45 degrees apart */
        objs[i] = obj_base(KIND_SPHERE, dv(RING_X(ring) + cos(a), sin(a), 15), dv(0, 0, 0));
        objs[i].p.sphere.radius = 0.3f;
    }
    objs[64] = obj_base(KIND_PLANE, dv(0, 0, 0), dv(0, 0, 0));
    objs[64].p.plane.normal = v3(0, 0, -1);
    objs[64].p.plane.displacement = -17; /* the plane z = 17, facing the rays */
    return build_scene(d, objs, 65);
}

/* Exact evaluations (lanes) per march step of rays through the middle of a ring, where
 * its eight spheres are all about as near and the step bound leaves no other ring near;
 * fails unless the search tests whole blocks (bound tests for all 72 padded lanes at every
 * step, exact evaluations in whole blocks of eight). */
static double exact_lanes_per_step(int interleaved)
{
    scene_desc d;
    scene *s = rings(&d, interleaved);
    object_rays rays;
    cr_assert_eq(object_rays_init(&rays, s), 0);
    rng r = rng_seeded(64);
    reset_counters();
    for (int i = 0; i < 1000; i++) {
        double x = RING_X(rng_int(&r, 8));
        vec3 from = v3((real)(x + rng_uniform(&r, -0.2, 0.2)), (real)rng_uniform(&r, -0.2, 0.2),
                       0);
        vec3 to = v3((real)(x + rng_uniform(&r, -0.2, 0.2)), (real)rng_uniform(&r, -0.2, 0.2),
                     17);
        object_rays_set_origin(&rays, s, from);
        object_rays_set_dir(&rays, s, v3_normalize(v3_sub(to, from)));
        march_primary(s, &rays);
    }
    double steps = (double)count_work[WORK_STEPS], bound = (double)count_work[WORK_BOUND];
    cr_assert_geq(bound / steps, 72, "%.1f bound tests per step: a vector search tests "
                  "every block of eight at every step, padding lanes included (72 lanes: "
                  "64 spheres and a plane)", bound / steps);
    cr_assert_eq(count_work[WORK_EXACT] % 8, 0, "%llu exact evaluations: a block is "
                 "evaluated whole, eight lanes", (unsigned long long)count_work[WORK_EXACT]);
    object_rays_free(&rays);
    free_scene(s, &d);
    return (double)count_work[WORK_EXACT] / steps;
}

/* A block is evaluated whole when any lane is a candidate, so blocks must hold
 * neighbours: in file order every block of the interleaved scene has a sphere of the
 * ring a ray passes, and every block is evaluated at every step. */
Test(lab6_lanes, neighbours_share_a_block)
{
    double grouped = exact_lanes_per_step(0), interleaved = exact_lanes_per_step(1);
    cr_log_info("exact lanes per step: %.1f grouped, %.1f interleaved", grouped,
                interleaved);
    cr_expect_leq(interleaved, 1.3 * grouped, "%.1f exact lanes per step when the file "
                  "interleaves 8 rings, %.1f when it lists them ring by ring (the reference: "
                  "equal; in file order 1.8 times as many): put "
                  "shapes that are near each other in the same block, whatever the file "
                  "order", interleaved, grouped);
}

/* 20 copies of one sphere among 40 others: the copies fill at least three blocks, and
 * wherever a copy is nearest, the lowest file index of the copies must win, however the
 * shapes were reordered and whichever lane kept them. */
Test(lab6_lanes, ties_across_blocks_go_to_the_lowest_file_index)
{
    rng r = rng_seeded(65);
    for (int trial = 0; trial < 20; trial++) {
        object_desc objs[60];
        for (int i = 0; i < 60; i++) objs[i] = random_object(&r, KIND_SPHERE);
        object_desc copy = random_object(&r, KIND_SPHERE);
        int first = -1;
        for (int c = 0; c < 20; c++) {
            int at = (7 + 3 * c + trial) % 60;
            objs[at] = copy;
            if (first < 0 || at < first) first = at;
        }
        scene_desc d;
        scene *s = build_scene(&d, objs, 60);
        truth_obj t = truth_of(&copy);
        for (int i = 0; i < 50; i++) {
            vec3 p = dv_to_vec3(random_point_near(&r, &t, i));
            int nearest = -2, want;
            real got = scene_distance(s, p, &nearest);
            real full = brute_force_distance(s, 60, p, &want);
            if (scene_object_distance(s, first, p) != full) continue; /* another is nearer */
            cr_assert(nearest == first && fabsf(got - full) <= 1e-4f * (1 + fabsf(full)),
                      "20 copies of a sphere, the first at "
                      "index %d: nearest = %d at %.9g (full evaluation %.9g)", first, nearest,
                      got, full);
        }
        free_scene(s, &d);
    }
}

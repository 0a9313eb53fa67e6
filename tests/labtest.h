/* labtest.h: what the per-lab tests (tests/labN/) share. They run in the counting
 * build (-DCOUNT_FLOPS), so a test can render a scene and read how much work the
 * stage did: the deterministic metric that each lab must move. */
#ifndef LABTEST_H
#define LABTEST_H

#include <criterion/criterion.h>
#include <stdio.h>

#include "count.h"
#include "testlib.h"

#ifndef COUNT_FLOPS
#error "the lab tests read the work counters: build them with -DCOUNT_FLOPS"
#endif

/* The work of one render of a scene file, counters zeroed first. */
typedef struct {
    int objects;
    double steps, exact, bound, mvm;
    double march_sqrt; /* square roots in the march phase (primary and shadow rays) */
} work_counts;

static inline work_counts render_counts(const char *path, int width, int height)
{
    char err[512];
    scene_desc d;
    cr_assert_eq(scene_load(path, &d, err, sizeof err), 0, "%s", err);
    scene *s = scene_build(&d);
    framebuffer fb;
    cr_assert(s && framebuffer_init(&fb, width, height) == 0, "out of memory");
    camera cam = camera_make(&d.camera, width, height);
    memset(count_flops, 0, sizeof count_flops);
    memset(count_work, 0, sizeof count_work);
    render(s, &cam, &fb);
    work_counts w = {d.object_count, (double)count_work[WORK_STEPS],
                     (double)count_work[WORK_EXACT], (double)count_work[WORK_BOUND],
                     (double)count_work[WORK_MVM], (double)count_flops[PHASE_MARCH][SQRT]};
    cr_assert_gt(w.steps, 0, "%s: the render took no steps", path);
    framebuffer_free(&fb);
    scene_free(s);
    scene_desc_free(&d);
    return w;
}

/* A scene of `count` random objects of the given kinds (cycled), seeded. */
static inline scene *random_scene(scene_desc *d, uint64_t seed, int count,
                                  const shape_kind *kinds, int kind_count)
{
    rng r = rng_seeded(seed);
    object_desc *objs = calloc((size_t)(count ? count : 1), sizeof *objs);
    for (int i = 0; i < count; i++) objs[i] = random_object(&r, kinds[i % kind_count]);
    scene *s = build_scene(d, objs, count);
    free(objs);
    return s;
}

/* The minimum of scene_object_distance over all objects and its first argmin. */
static inline real brute_force_distance(const scene *s, int count, vec3 p, int *nearest)
{
    real best = INFINITY;
    *nearest = -1;
    for (int i = 0; i < count; i++) {
        real d = scene_object_distance(s, i, p);
        if (d < best) best = d, *nearest = i;
    }
    return best;
}

/* A point in the region where random_object() puts its objects, and around it. */
static inline vec3 random_scene_point(rng *r)
{
    return v3((real)rng_uniform(r, -10, 10), (real)rng_uniform(r, -6, 6),
              (real)rng_uniform(r, -4, 20));
}

static const shape_kind ALL_KINDS[] = {KIND_SPHERE, KIND_BOX, KIND_TORUS, KIND_CONE,
                                       KIND_OCTAHEDRON, KIND_PLANE};

/* At random points around a random scene of all kinds: scene_distance() gives exactly
 * the minimum of the full evaluation, and a nearest object of it. */
static inline void expect_nearest_equals_full_evaluation(uint64_t seed, int count)
{
    scene_desc d;
    scene *s = random_scene(&d, seed, count, ALL_KINDS, 6);
    rng r = rng_seeded(seed * 11);
    for (int i = 0; i < 4000; i++) {
        vec3 p = random_scene_point(&r);
        int got_id, want_id;
        real got = scene_distance(s, p, &got_id);
        real want = brute_force_distance(s, d.object_count, p, &want_id);
        cr_assert_eq(got, want, "at (%g, %g, %g): nearest distance %.9g, full evaluation "
                     "%.9g", p.x, p.y, p.z, got, want);
        cr_assert(got_id >= 0 && scene_object_distance(s, got_id, p) == want,
                  "at (%g, %g, %g): object %d is not a nearest one (%d is)", p.x, p.y, p.z,
                  got_id, want_id);
    }
    free_scene(s, &d);
}

#endif

/* marchtest.h: the lab tests of the object-space stages (5 and up) share this check: the
 * stage's march against a world-space march written here, evaluating every object. */
#ifndef MARCHTEST_H
#define MARCHTEST_H

#include "labtest.h"
#include "march.h" /* object_rays, march_primary(): the stage's own */
#include "params.h"

/* Random rays through a random scene of `count` objects of every kind: the same object is
 * hit at the same distance (within rounding: object-space points differ from world-space
 * ones in the last bits, which can move a step across a threshold). */
static inline void expect_march_hits_the_world_space_march(uint64_t seed, int count,
                                                           int ray_count)
{
    scene_desc d;
    scene *s = random_scene(&d, seed, count, ALL_KINDS, 6);
    object_rays rays;
    cr_assert_eq(object_rays_init(&rays, s), 0);
    rng r = rng_seeded(seed * 11);
    int rays_tested = 0, id_mismatch = 0;
    for (int i = 0; i < ray_count; i++) {
        vec3 o = v3((real)rng_uniform(&r, -3, 3), (real)rng_uniform(&r, -3, 3), -5);
        vec3 target = v3((real)rng_uniform(&r, -8, 8), (real)rng_uniform(&r, -4, 4), 15);
        vec3 dir = v3_normalize(v3_sub(target, o));
        object_rays_set_origin(&rays, s, o);
        object_rays_set_dir(&rays, s, dir);
        hit got = march_primary(s, &rays);
        /* the world-space march, evaluating every object exactly */
        real t = 0;
        int want = -1;
        for (int step = 0; step < MAX_STEPS && t < MAX_DISTANCE; step++) {
            int nearest;
            real dist = brute_force_distance(s, d.object_count, v3_madd(o, dir, t), &nearest);
            if (dist <= HIT_THRESHOLD(t)) {
                want = nearest;
                break;
            }
            t += dist;
        }
        rays_tested++;
        if (got.id != want) {
            id_mismatch++;
            continue;
        }
        if (want >= 0)
            cr_expect_leq(fabs(got.t - t), 2 * HIT_THRESHOLD(t) + 1e-4,
                          "ray %d: hit at t = %.6g, the world-space march at %.6g", i, got.t,
                          t);
    }
    cr_expect_leq(id_mismatch, rays_tested / 100, "%d of %d rays hit another object than "
                  "the world-space march", id_mismatch, rays_tested);
    object_rays_free(&rays);
    free_scene(s, &d);
}

#endif

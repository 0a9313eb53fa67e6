/* Lab 6, AVX2: every lane computes what the scalar code computes, padding included. */
#include <float.h>

#include "labtest.h"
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

Test(lab6, vector_lanes_equal_the_scalar_distances)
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

/* Nine shapes of a kind fill one vector and one lane of the next: the padding lanes
 * must never be nearest and the ninth shape must be found. */
Test(lab6, padding_lanes_never_win_and_the_tail_shape_counts)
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

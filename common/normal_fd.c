/* normal_fd.c: the normalised gradient of one object's distance d, estimated
 * with central differences: g_i = d(p + h e_i) - d(p - h e_i), six calls.
 *
 * The step h weighs two errors against each other.
 * - Truncation grows with h: the difference averages the gradient over
 *   [p - h, p + h], so it is off by about (h / R)^2 / 6 on a surface of
 *   curvature radius R, and it blends the two faces of an edge over a band of
 *   width 2h.
 * - Rounding shrinks with h: a distance at a world point p is off by a few
 *   units in the last place of L = |p.x| + |p.y| + |p.z| (about
 *   REAL_EPSILON * L: stage 1's 4x4 transform sums products of all three
 *   coordinates into each object-space one, then cancels the object's
 *   position), and the difference divides that error by 2h.
 *
 * Both scale with the scene, so h follows the scale of the point, the hit
 * distance t, as the hit threshold HIT_EPS * t does: h = NORMAL_DELTA * t is
 * the same fraction of a pixel at every scale, and a scene scaled by any
 * factor gets the same normals.
 * - Float: NORMAL_DELTA = 3e-5 (0.06 of a pixel at 1080 rows and fov 30, a
 *   33rd of the hit threshold). Near the origin (L ~ t) each component's
 *   rounding error is then a few 1e-7 / 6e-5, under 1%. Measured against
 *   analytic normals in double precision at t ~ 15 (bench/README.md, "Scale
 *   and offset"), 2e-5 to 3e-5 is the optimum: 1e-4 blurs the edges of boxes
 *   and octahedra, 1e-5 shows rounding noise on tori.
 * - Double: rounding is 2^29 times smaller, so the step can be 1e-6 t: a
 *   thousandth of float's truncation, and a rounding error near 1e-10.
 *
 * Far from the origin (L much larger than t) rounding wins, so h never goes
 * below 32 units in the last place of L: p +- h stays distinct from p and each
 * component's rounding error stays at a few percent. In float this floor takes
 * over beyond L = 8 t (1e4 from the origin along one axis it is 0.04, where a
 * float's spacing is 1e-3), and there the normal is only as good as the
 * distances allow: of 16 to 64 units measured 1e3 and 1e4 from the origin, 32
 * had the smallest worst case. L summed over the axes, not the largest
 * coordinate, makes a point moved along two or three axes lose far less at
 * 1e3 (along x and z: 1.5% of the pixels off at worst, not 4%; 0.6% along one
 * axis); at 1e4, where neither keeps the standard tier, it does a little worse
 * (10% against 8%). In double the floor takes over beyond L = 1e8 t. */
#include "normal_fd.h"
#include "params.h"

#define ROUNDING_FLOOR_ULPS 32

vec3 normal_by_differences(const scene *s, int index, vec3 p, real t)
{
    real magnitude = fabs(p.x) + fabs(p.y) + fabs(p.z);
    const real h = real_max(NORMAL_DELTA * t, magnitude * ROUNDING_FLOOR_ULPS * REAL_EPSILON);
    vec3 g = v3(scene_object_distance(s, index, v3(p.x + h, p.y, p.z)) -
                    scene_object_distance(s, index, v3(p.x - h, p.y, p.z)),
                scene_object_distance(s, index, v3(p.x, p.y + h, p.z)) -
                    scene_object_distance(s, index, v3(p.x, p.y - h, p.z)),
                scene_object_distance(s, index, v3(p.x, p.y, p.z + h)) -
                    scene_object_distance(s, index, v3(p.x, p.y, p.z - h)));
    FLOPS(ADD, 9);
    WORK(WORK_NORMALS, 1);
    /* a zero gradient (at a centre, say) has no direction: any unit vector will do */
    if (!(v3_length2(g) > 0) || !v3_is_finite(g)) return v3(0, 1, 0);
    return v3_normalize(g);
}

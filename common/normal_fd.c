/* normal_fd.c: the normalised gradient of one object's distance, estimated
 * with central differences of step NORMAL_DELTA (world units), or larger far
 * from the origin: p + h must differ from p by many units in the last place,
 * so h is at least 32 such units of the largest coordinate. */
#include "normal_fd.h"
#include "params.h"

vec3 normal_by_differences(const scene *s, int index, vec3 p)
{
    real largest = real_max(fabs(p.x), real_max(fabs(p.y), fabs(p.z)));
    const real h = real_max(NORMAL_DELTA, largest * 32 * REAL_EPSILON);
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

/* normal_fd.c: the normalised gradient of one object's distance, estimated
 * with central differences of step NORMAL_DELTA (world units). */
#include "normal_fd.h"
#include "params.h"

vec3 normal_by_differences(const scene *s, int index, vec3 p)
{
    const real h = NORMAL_DELTA;
    vec3 g = v3(scene_object_distance(s, index, v3(p.x + h, p.y, p.z)) -
                    scene_object_distance(s, index, v3(p.x - h, p.y, p.z)),
                scene_object_distance(s, index, v3(p.x, p.y + h, p.z)) -
                    scene_object_distance(s, index, v3(p.x, p.y - h, p.z)),
                scene_object_distance(s, index, v3(p.x, p.y, p.z + h)) -
                    scene_object_distance(s, index, v3(p.x, p.y, p.z - h)));
    FLOPS(ADD, 9);
    WORK(WORK_NORMALS, 1);
    return v3_normalize(g);
}

/* camera.c: the course's camera model (fov is vertical, +z is forward). */
#include "camera.h"

camera camera_make(const camera_desc *d, int width, int height)
{
    camera c;
    c.position = d->position;
    c.rotation = mat3_rotation_deg(d->rotation);
    FLOPS(TAN, 1);
    c.tan_half = tan(d->fov * (real)3.14159265358979323846 / 360);
    c.aspect = (real)width / (real)height;
    c.width = width;
    c.height = height;
    return c;
}

vec3 camera_plane_point(const camera *c, real u, real v)
{
    real x = (2 * u / c->width - 1) * c->aspect * c->tan_half;
    real y = (1 - 2 * v / c->height) * c->tan_half;
    FLOPS(ADD, 2);
    FLOPS(MUL, 5);
    FLOPS(DIV, 2);
    return v3(x, y, 1);
}

ray camera_ray(const camera *c, int px, int py)
{
    vec3 plane = camera_plane_point(c, px + (real)0.5, py + (real)0.5);
    FLOPS(ADD, 2);
    vec3 dir = mat3_apply(&c->rotation, v3_normalize(plane));
    return (ray){c->position, dir};
}

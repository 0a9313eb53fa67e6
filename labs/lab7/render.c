/* render.c: one primary ray per pixel, shaded where it hits; each ray is
 * carried into every shape's space before it is marched. */
// TODO(lab7): new files cull.h and cull.c: the reach of a ray, the cone of a tile's rays,
// TODO(lab7): and cull(), the shapes a tile can need, slice by slice (see the README)
#include <stdio.h>
#include <stdlib.h>

#include "shade.h"

void render(const scene *s, const camera *cam, framebuffer *fb)
{
    object_rays primary, shadow;
    if (object_rays_init(&primary, s) || object_rays_init(&shadow, s)) {
        fprintf(stderr, "render: out of memory for object-space rays\n");
        exit(1);
    }
    /* every camera ray starts at the camera: its origin is transformed once */
    object_rays_set_origin(&primary, s, cam->position);
    // TODO(lab7): tiles of TILE x TILE pixels: cull() for the tile's primary rays, then
    // TODO(lab7): march them in packets of eight (4 x 2 pixels), one ray per lane
    for (int y = 0; y < fb->height; y++) {
        for (int x = 0; x < fb->width; x++) {
            size_t i = (size_t)y * fb->width + x;
            ray r = camera_ray(cam, x, y);
            COUNT_PHASE(PHASE_MARCH);
            object_rays_set_dir(&primary, s, r.dir);
            hit h = march_primary(s, &primary);
            COUNT_PHASE(PHASE_SHADE);
            fb->id[i] = h.id;
            fb->steps[i] = h.steps;
            fb->depth[i] = h.t;
            if (h.id < 0) {
                fb->color[i] = v3(0, 0, 0);
                fb->normal[i] = v3(0, 0, 0);
                continue;
            }
            vec3 n = scene_normal(s, h.id, v3_madd(r.origin, r.dir, h.t), h.t);
            fb->normal[i] = n;
            fb->color[i] = shade(s, &shadow, r, h, n);
        }
    }
    object_rays_free(&primary);
    object_rays_free(&shadow);
}

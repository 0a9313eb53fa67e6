/* render.c: one primary ray per pixel, shaded where it hits. */
#include "shade.h"

void render(const scene *s, const camera *cam, framebuffer *fb)
{
    for (int y = 0; y < fb->height; y++) {
        for (int x = 0; x < fb->width; x++) {
            size_t i = (size_t)y * fb->width + x;
            ray r = camera_ray(cam, x, y);
            COUNT_PHASE(PHASE_MARCH);
            // TODO(lab5): every camera ray starts at the camera: transform that origin once.
            hit h = march_primary(s, r);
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
            fb->color[i] = shade(s, r, h, n);
        }
    }
}

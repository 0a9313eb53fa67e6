/* camera.h: pinhole camera rays, one through the centre of each pixel. */
#ifndef CAMERA_H
#define CAMERA_H

#include "mat.h"
#include "scene_desc.h"

typedef struct {
    vec3 origin;  /* world space */
    vec3 dir;     /* world space, unit length */
} ray;

typedef struct {
    vec3 position;
    mat3 rotation;   /* camera -> world */
    real tan_half;   /* tan(fov / 2) */
    real aspect;     /* width / height */
    int width, height;
} camera;

camera camera_make(const camera_desc *d, int width, int height);

/* The ray through the centre of pixel (px, py); py = 0 is the top row. */
ray camera_ray(const camera *c, int px, int py);

/* The point (x, y, 1) of the image plane, in the camera's own space (unrotated), at image
 * position (u, v) in pixels: the centre of pixel (px, py) is at (px + 0.5, py + 0.5).
 * camera_ray's direction is this point normalised and rotated into world space. */
vec3 camera_plane_point(const camera *c, real u, real v);

#endif

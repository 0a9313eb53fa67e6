/* image.h: the framebuffer a stage renders into, and image files.
 *
 * A stage fills every field for every pixel; the command line then writes the
 * shaded colour or one auxiliary output (AOV) of it. */
#ifndef IMAGE_H
#define IMAGE_H

#include <stddef.h>

#include "vec.h"

typedef enum { AOV_SHADED, AOV_DEPTH, AOV_NORMAL, AOV_ID, AOV_STEPS, AOV_COUNT } aov_kind;
extern const char *const aov_names[AOV_COUNT];

typedef struct {
    int width, height;
    vec3 *color;   /* outgoing radiance (before exposure); black for a miss */
    real *depth;   /* ray parameter t of the hit, world units; MAX_DISTANCE for a miss */
    vec3 *normal;  /* unit surface normal at the hit, world space; 0 for a miss */
    int *id;       /* index of the hit object in the scene file; -1 for a miss */
    int *steps;    /* march steps of the primary ray */
} framebuffer;

int framebuffer_init(framebuffer *fb, int width, int height);
void framebuffer_free(framebuffer *fb);

/* 8-bit value of a radiance: clamp((EXPOSURE * v)^GAMMA, 0, 1) * 255, truncated.
 * NaN maps to 0, so a bad pixel shows as black instead of undefined bytes. */
unsigned char image_to_byte(real v);

/* Writes `aov` of fb to path: binary PPM (.ppm, 8-bit) or PFM (.pfm, float).
 * The file appears complete or not at all (temporary file, then rename).
 * Returns 0, or -1 with one line in err. */
int image_write(const framebuffer *fb, aov_kind aov, const char *path, char *err,
                size_t errlen);

/* 1 if the file name ends in .ppm or .pfm */
int image_path_supported(const char *path);

#endif

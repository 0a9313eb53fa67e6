/* image.c: PPM and PFM output, written atomically. */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "image.h"
#include "params.h"

const char *const aov_names[AOV_COUNT] = {"shaded", "depth", "normal", "id", "steps"};

int framebuffer_init(framebuffer *fb, int width, int height)
{
    size_t n = (size_t)width * (size_t)height;
    fb->width = width;
    fb->height = height;
    fb->color = calloc(n, sizeof *fb->color);
    fb->depth = calloc(n, sizeof *fb->depth);
    fb->normal = calloc(n, sizeof *fb->normal);
    fb->id = calloc(n, sizeof *fb->id);
    fb->steps = calloc(n, sizeof *fb->steps);
    if (fb->color && fb->depth && fb->normal && fb->id && fb->steps) return 0;
    framebuffer_free(fb);
    return -1;
}

void framebuffer_free(framebuffer *fb)
{
    free(fb->color);
    free(fb->depth);
    free(fb->normal);
    free(fb->id);
    free(fb->steps);
    memset(fb, 0, sizeof *fb);
}

unsigned char image_to_byte(real v)
{
    real x = pow(EXPOSURE * v, GAMMA);
    if (!real_is_finite(x)) return 0; /* NaN or Inf: black, and counted by the driver */
    if (!(x > 0)) return 0;
    if (x > 1) x = 1;
    return (unsigned char)(x * 255);
}

/* A colour for an object index, so that neighbouring indices differ. */
static vec3 id_color(int id)
{
    if (id < 0) return v3(0, 0, 0);
    unsigned h = (unsigned)id * 2654435761u;
    return v3((real)((h >> 8) & 255) / 255, (real)((h >> 16) & 255) / 255,
              (real)((h >> 24) & 255) / 255);
}

/* A heat map from dark blue (few steps) through red to yellow (STEPS_HOT or more). */
static vec3 heat_color(int steps)
{
    const real hot = 128;
    real u = real_clamp((real)steps / hot, 0, 1);
    return v3(real_clamp(3 * u - 0.5f, 0, 1), real_clamp(3 * u - 1.5f, 0, 1),
              real_clamp(u < 0.33f ? 0.3f + 2 * u : 1.5f - 1.5f * u, 0, 1));
}

/* The float value of pixel i for a PFM file. */
static vec3 pixel_float(const framebuffer *fb, aov_kind aov, size_t i)
{
    switch (aov) {
    case AOV_SHADED: return v3_scale(fb->color[i], EXPOSURE);
    case AOV_DEPTH: return v3(fb->depth[i], fb->depth[i], fb->depth[i]);
    case AOV_NORMAL: return fb->normal[i];
    case AOV_ID: return v3((real)fb->id[i], (real)fb->id[i], (real)fb->id[i]);
    default: return v3((real)fb->steps[i], (real)fb->steps[i], (real)fb->steps[i]);
    }
}

/* The 8-bit colour of pixel i for a PPM file (AOVs become pictures for people). */
static void pixel_bytes(const framebuffer *fb, aov_kind aov, size_t i, unsigned char *out)
{
    vec3 c;
    switch (aov) {
    case AOV_SHADED:
        out[0] = image_to_byte(fb->color[i].x);
        out[1] = image_to_byte(fb->color[i].y);
        out[2] = image_to_byte(fb->color[i].z);
        return;
    case AOV_DEPTH: {
        real g = fb->id[i] < 0 ? 0 : 1 - fb->depth[i] / MAX_DISTANCE;
        c = v3(g, g, g);
        break;
    }
    case AOV_NORMAL:
        c = fb->id[i] < 0 ? v3(0, 0, 0) : v3_add(v3_scale(fb->normal[i], 0.5f), v3(.5f, .5f, .5f));
        break;
    case AOV_ID: c = id_color(fb->id[i]); break;
    default: c = heat_color(fb->steps[i]); break;
    }
    real rgb[3] = {c.x, c.y, c.z};
    for (int k = 0; k < 3; k++) {
        real v = real_clamp(rgb[k], 0, 1);
        out[k] = (unsigned char)(real_is_finite(v) ? v * 255 : 0);
    }
}

static int ends_with(const char *s, const char *suffix)
{
    size_t n = strlen(s), m = strlen(suffix);
    return n >= m && strcmp(s + n - m, suffix) == 0;
}

int image_path_supported(const char *path)
{
    return ends_with(path, ".ppm") || ends_with(path, ".pfm");
}

static int write_pixels(FILE *f, const framebuffer *fb, aov_kind aov, int pfm)
{
    if (pfm) {
        /* PFM: little-endian floats (negative scale), rows from bottom to top */
        if (fprintf(f, "PF\n%d %d\n-1.0\n", fb->width, fb->height) < 0) return -1;
        float *row = malloc(sizeof(float) * 3 * (size_t)fb->width);
        if (!row) return -1;
        for (int y = fb->height - 1; y >= 0; y--) {
            for (int x = 0; x < fb->width; x++) {
                vec3 v = pixel_float(fb, aov, (size_t)y * fb->width + x);
                row[3 * x] = (float)v.x, row[3 * x + 1] = (float)v.y, row[3 * x + 2] = (float)v.z;
            }
            if (fwrite(row, sizeof(float) * 3, (size_t)fb->width, f) != (size_t)fb->width) {
                free(row);
                return -1;
            }
        }
        free(row);
        return 0;
    }
    if (fprintf(f, "P6\n%d %d\n255\n", fb->width, fb->height) < 0) return -1;
    unsigned char *row = malloc(3 * (size_t)fb->width);
    if (!row) return -1;
    for (int y = 0; y < fb->height; y++) {
        for (int x = 0; x < fb->width; x++)
            pixel_bytes(fb, aov, (size_t)y * fb->width + x, row + 3 * x);
        if (fwrite(row, 3, (size_t)fb->width, f) != (size_t)fb->width) {
            free(row);
            return -1;
        }
    }
    free(row);
    return 0;
}

int image_write(const framebuffer *fb, aov_kind aov, const char *path, char *err,
                size_t errlen)
{
    if (!image_path_supported(path)) {
        snprintf(err, errlen, "%s: output: unsupported extension (use .ppm or .pfm)", path);
        return -1;
    }
    /* the temporary file sits beside the target, so rename() stays atomic */
    size_t n = strlen(path);
    char *tmp = malloc(n + 16);
    if (!tmp) {
        snprintf(err, errlen, "%s: output: out of memory", path);
        return -1;
    }
    snprintf(tmp, n + 16, "%s.tmp.XXXXXX", path);
    int fd = mkstemp(tmp);
    if (fd >= 0) fchmod(fd, 0644); /* mkstemp makes 0600; outputs are for sharing */
    FILE *f = fd >= 0 ? fdopen(fd, "wb") : NULL;
    if (!f) {
        snprintf(err, errlen, "%s: output: cannot create: %s", path, strerror(errno));
        if (fd >= 0) {
            close(fd);
            unlink(tmp);
        }
        free(tmp);
        return -1;
    }
    int is_pfm = ends_with(path, ".pfm");
    int rc = write_pixels(f, fb, aov, is_pfm);
    int close_rc = fclose(f);
    if (rc || close_rc) {
        snprintf(err, errlen, "%s: output: write failed: %s", path, strerror(errno));
        unlink(tmp);
        free(tmp);
        return -1;
    }
    if (rename(tmp, path) != 0) {
        snprintf(err, errlen, "%s: output: cannot rename into place: %s", path,
                 strerror(errno));
        unlink(tmp);
        free(tmp);
        return -1;
    }
    free(tmp);
    return 0;
}

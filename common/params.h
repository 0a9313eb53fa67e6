/* params.h: the constants of the rendering model (see README "Rendering model").
 *
 * They are compile-time constants so that the march loop sees literals; the
 * speed/accuracy sweep of the benchmarks rebuilds a stage with other values,
 * e.g. make solution1 EXTRA_CFLAGS='-DHIT_EPS=0.002'. Distances are in world
 * units. The hit threshold and the normals' step are relative to t, so they
 * scale with a scene; MAX_DISTANCE and FOG_SIGMA are world-unit constants, so a
 * scene scaled by s renders the same picture only with MAX_DISTANCE * s and
 * FOG_SIGMA / s^3 (the stress suite's scale family builds them so). */
#ifndef PARAMS_H
#define PARAMS_H

#ifndef MAX_DISTANCE
#define MAX_DISTANCE 100.0f /* D: a ray that gets this far hits nothing */
#endif
#ifndef HIT_EPS
#define HIT_EPS 0.001f      /* a hit is distance <= HIT_EPS * t (relative threshold) */
#endif
/* The hit rule. Relative by default: the threshold grows with t like a pixel's
 * footprint does. -DHIT_ABSOLUTE makes it a fixed HIT_EPS world units. */
#ifdef HIT_ABSOLUTE
#define HIT_THRESHOLD(t) ((real)HIT_EPS)
#else
#define HIT_THRESHOLD(t) (HIT_EPS * (t))
#endif
#ifndef MAX_STEPS
#define MAX_STEPS 1024      /* step cap of one march; the published renderer had none */
#endif
/* The central-difference step of numerical normals, relative: h = NORMAL_DELTA * t.
 * Rounding sets how small it may be, so each precision has its own (normal_fd.c). */
#ifndef NORMAL_DELTA
#ifdef REAL_DOUBLE
#define NORMAL_DELTA 1e-6
#else
#define NORMAL_DELTA 3e-5f
#endif
#endif
#ifndef SHADOW_K
#define SHADOW_K 3.0f       /* soft-shadow sharpness: larger is harder */
#endif
#ifndef FOG_SIGMA
#define FOG_SIGMA 4e-6f     /* fog: colour *= exp(-FOG_SIGMA * t^3), per world unit cubed */
#endif

#define K_DIFFUSE 1.0f
#define K_AMBIENT 0.0075f
#define K_SPECULAR_PER_REFLECTION 0.4f /* ks = 0.4 * reflection */
#define EXPOSURE 1250.0f               /* image value = EXPOSURE * radiance */
#define GAMMA 0.45f                    /* 8-bit value = (EXPOSURE * radiance)^GAMMA */

#endif

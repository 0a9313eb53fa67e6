/* params.h: the constants of the rendering model (see README "Rendering model").
 *
 * They are compile-time constants so that the march loop sees literals; the
 * speed/accuracy sweep of the benchmarks rebuilds a stage with other values,
 * e.g. make solution1 EXTRA_CFLAGS='-DHIT_EPS=0.002'. Distances are in world
 * units. */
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
#ifndef NORMAL_DELTA
#define NORMAL_DELTA 1e-4f  /* central-difference step of numerical normals */
#endif
#ifndef SHADOW_K
#define SHADOW_K 3.0f       /* soft-shadow sharpness: larger is harder */
#endif

#define K_DIFFUSE 1.0f
#define K_AMBIENT 0.0075f
#define K_SPECULAR_PER_REFLECTION 0.4f /* ks = 0.4 * reflection */
#define FOG_SIGMA 4e-6f                /* fog: colour *= exp(-sigma * t^3) */
#define EXPOSURE 1250.0f               /* image value = EXPOSURE * radiance */
#define GAMMA 0.45f                    /* 8-bit value = (EXPOSURE * radiance)^GAMMA */

#endif

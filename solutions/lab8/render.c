/* render.c: the image in tiles of TILE x TILE pixels, each marched in packets of eight
 * rays (PACKET_W x 2 pixels). A tile first finds the shapes its primary rays can need;
 * once they are marched, per light, the shapes its shadow rays can need. The tiles are
 * shared out among threads as each thread becomes free (tiles cost very different times);
 * each thread has its own scratch and renders a tile into its own buffer, then stores it. */
#include <omp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "shade.h"
#include "threads.h"
#define PACKET_W 4 /* a packet is PACKET_W x (LANES / PACKET_W) pixels */

typedef struct {
    tile_shapes primary, shadow;
    packet pk;
    ray rays[TILE * TILE];  /* the tile's camera rays, row by row */
    vec3 point[TILE * TILE]; /* and where they hit */
    float *shadow_of;       /* per pixel of the tile, per light: its soft shadow */
    /* the tile's pixels, row by row: written here, not in the shared framebuffer, where
     * a cache line on the edge of two tiles would go back and forth between two cores */
    vec3 color[TILE * TILE], normal[TILE * TILE];
    real depth[TILE * TILE];
    int id[TILE * TILE], steps[TILE * TILE];
} tile_work;

/* Lane j of a packet of rays: a ray, or none (t_max = 0, the values finite). */
static void set_lane(ray8 *r, int j, vec3 origin, vec3 dir, real t_min, real t_max)
{
    r->origin[0][j] = origin.x, r->origin[1][j] = origin.y, r->origin[2][j] = origin.z;
    r->dir[0][j] = dir.x, r->dir[1][j] = dir.y, r->dir[2][j] = dir.z;
    r->t_min[j] = t_min, r->t_max[j] = t_max;
    if (t_min < t_max) r->lanes |= 1 << j;
}

/* The pixel of lane j of the packet at (px, py), as its place in the tile at (x0, y0) of
 * width w and height h; -1 if the lane is outside the tile. */
static int lane_pixel(int px, int py, int j, int w, int h)
{
    int x = px + j % PACKET_W, y = py + j / PACKET_W;
    return x < w && y < h ? y * TILE + x : -1;
}

static void out_of_memory(void)
{
    fprintf(stderr, "render: out of memory for the shapes of a tile\n");
    exit(1);
}

/* Copies the tile's tw x th pixels into the framebuffer at (x0, y0): one burst of writes
 * per tile and row, so two threads seldom touch a cache line of the image at once. */
static void store_tile(framebuffer *fb, const tile_work *w, int x0, int y0, int tw, int th)
{
    for (int y = 0; y < th; y++) {
        size_t i = (size_t)(y0 + y) * fb->width + x0;
        int k = y * TILE;
        memcpy(&fb->color[i], &w->color[k], (size_t)tw * sizeof *fb->color);
        memcpy(&fb->normal[i], &w->normal[k], (size_t)tw * sizeof *fb->normal);
        memcpy(&fb->depth[i], &w->depth[k], (size_t)tw * sizeof *fb->depth);
        memcpy(&fb->id[i], &w->id[k], (size_t)tw * sizeof *fb->id);
        memcpy(&fb->steps[i], &w->steps[k], (size_t)tw * sizeof *fb->steps);
    }
}

/* Renders the tile at (x0, y0) into w, then stores it in fb. 0, or -1 out of memory. */
static int render_tile(const scene *s, const camera *cam, framebuffer *fb, tile_work *w,
                       int x0, int y0)
{
    int tw = x0 + TILE < fb->width ? TILE : fb->width - x0;
    int th = y0 + TILE < fb->height ? TILE : fb->height - y0;
    for (int y = 0; y < th; y++)
        for (int x = 0; x < tw; x++) w->rays[y * TILE + x] = camera_ray(cam, x0 + x, y0 + y);
    COUNT_PHASE(PHASE_MARCH);
    ray_cone cone = primary_cone(cam, x0, y0, x0 + tw, y0 + th);
    if (cull(s, &cone, hit_reach(), &w->primary)) return -1;
    vec3 lo = v3(INFINITY, INFINITY, INFINITY), hi = v3(-INFINITY, -INFINITY, -INFINITY);
    for (int py = 0; py < th; py += LANES / PACKET_W) {
        for (int px = 0; px < tw; px += PACKET_W) {
            COUNT_PHASE(PHASE_MARCH);
            ray8 r = {.lanes = 0};
            for (int j = 0; j < LANES; j++) {
                int k = lane_pixel(px, py, j, tw, th);
                const ray *cr = &w->rays[k < 0 ? 0 : k];
                set_lane(&r, j, cr->origin, cr->dir, 0, k < 0 ? 0 : MAX_DISTANCE);
            }
            packet_prepare(&w->pk, &w->primary, &r, hit_reach());
            hit h[LANES];
            march_primary(&w->pk, h);
            COUNT_PHASE(PHASE_SHADE);
            for (int j = 0; j < LANES; j++) {
                int k = lane_pixel(px, py, j, tw, th);
                if (k < 0) continue;
                w->id[k] = h[j].id;
                w->steps[k] = h[j].steps;
                w->depth[k] = h[j].t;
                w->normal[k] = v3(0, 0, 0);
                if (h[j].id < 0) continue;
                vec3 p = w->point[k] = v3_madd(w->rays[k].origin, w->rays[k].dir, h[j].t);
                w->normal[k] = scene_normal(s, h[j].id, p, h[j].t);
                lo = v3(real_min(lo.x, p.x), real_min(lo.y, p.y), real_min(lo.z, p.z));
                hi = v3(real_max(hi.x, p.x), real_max(hi.y, p.y), real_max(hi.z, p.z));
            }
        }
    }
    /* the ball about the hit points, from which the tile's shadow rays start */
    vec3 centre = v3_scale(v3_add(lo, hi), (real)0.5);
    real radius = v3_length(v3_sub(hi, lo)) * (real)0.5;
    for (int l = 0; lo.x <= hi.x && l < s->light_count; l++) {
        COUNT_PHASE(PHASE_MARCH);
        ray_cone cone_l = shadow_cone(centre, radius, s->lights[l].position);
        if (cull(s, &cone_l, shadow_reach(), &w->shadow)) return -1;
        for (int py = 0; py < th; py += LANES / PACKET_W) {
            for (int px = 0; px < tw; px += PACKET_W) {
                COUNT_PHASE(PHASE_SHADE);
                ray8 r = {.lanes = 0};
                for (int j = 0; j < LANES; j++) {
                    int k = lane_pixel(px, py, j, tw, th);
                    vec3 p = k < 0 || w->id[k] < 0 ? centre : w->point[k];
                    real dist, dist2;
                    vec3 wi = toward_light(&s->lights[l], p, &dist, &dist2);
                    /* a ray only where the light is above the surface (shade reads it) */
                    int lit = k >= 0 && w->id[k] >= 0 && v3_dot(w->normal[k], wi) > 0;
                    FLOPS(CMP, 1);
                    set_lane(&r, j, p, wi, HIT_EPS, lit ? dist : 0);
                }
                float res[LANES];
                COUNT_PHASE(PHASE_MARCH);
                if (r.lanes) {
                    packet_prepare(&w->pk, &w->shadow, &r, shadow_reach());
                    march_shadow(&w->pk, res);
                }
                for (int j = 0; j < LANES; j++) {
                    int k = lane_pixel(px, py, j, tw, th);
                    if (k >= 0) /* no ray: nothing between, or the light is behind */
                        w->shadow_of[k * s->light_count + l] = r.lanes >> j & 1 ? res[j] : 1;
                }
            }
        }
    }
    COUNT_PHASE(PHASE_SHADE);
    for (int k = 0; k < TILE * th; k++) {
        if (k % TILE >= tw) continue;
        w->color[k] = v3(0, 0, 0);
        if (w->id[k] < 0) continue;
        hit h = {w->id[k], w->depth[k], w->steps[k]};
        w->color[k] = shade(s, w->rays[k], h, w->normal[k], &w->shadow_of[k * s->light_count]);
    }
    store_tile(fb, w, x0, y0, tw, th);
    return 0;
}

static void tile_work_free(tile_work *w)
{
    if (!w) return;
    tile_shapes_free(&w->primary);
    tile_shapes_free(&w->shadow);
    packet_free(&w->pk);
    free(w->shadow_of);
    free(w);
}

/* A thread's scratch: its tile's shape lists, packet, rays and pixels. NULL out of memory. */
static tile_work *tile_work_new(const scene *s)
{
    tile_work *w = aligned_alloc(32, (sizeof(tile_work) + 31) / 32 * 32); /* packet: AVX2 */
    if (!w) return NULL;
    w->shadow_of = malloc((size_t)TILE * TILE * (size_t)s->light_count * sizeof(float));
    int failed = !w->shadow_of; /* every part is made, or left empty for tile_work_free */
    failed |= tile_shapes_init(&w->primary, s) != 0;
    failed |= tile_shapes_init(&w->shadow, s) != 0;
    failed |= packet_init(&w->pk, s) != 0;
    if (!failed) return w;
    tile_work_free(w);
    return NULL;
}

#ifndef TILE_SCHEDULE
#define TILE_SCHEDULE dynamic /* a knob: -DTILE_SCHEDULE=static deals the tiles out in advance */
#endif

void render(const scene *s, const camera *cam, framebuffer *fb)
{
    int across = (fb->width + TILE - 1) / TILE, tiles = across * ((fb->height + TILE - 1) / TILE);
    int threads = render_threads > 0 ? render_threads : threads_available();
    int failed = 0, used = 1;
#pragma omp parallel num_threads(threads) reduction(| : failed)
    {
        tile_work *w = tile_work_new(s); /* each thread's own, first touched by it */
        failed = !w;
        /* dynamic: a free thread takes the next tile, so a costly tile delays no one */
#pragma omp for schedule(TILE_SCHEDULE)
        for (int t = 0; t < tiles; t++) {
            TILE_COST_START(c0); /* a knob of bench/threads.py: see threads.h */
            if (!failed) failed = render_tile(s, cam, fb, w, t % across * TILE, t / across * TILE);
            TILE_COST_REPORT(c0, t % across * TILE, t / across * TILE, omp_get_thread_num());
        }
        tile_work_free(w);
#pragma omp single nowait
        used = omp_get_num_threads();
    }
    render_threads_used = used;
    if (failed) out_of_memory();
}

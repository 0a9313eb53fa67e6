/* render.c: the image in tiles of TILE x TILE pixels, each marched in packets of eight
 * rays (PACKET_W x 2 pixels). A tile first finds the shapes its primary rays can need;
 * once they are marched, per light, the shapes its shadow rays can need. */
// TODO(lab8): <omp.h>, and threads.h: render_threads (--threads) and render_threads_used
#include <stdio.h>
#include <stdlib.h>

#include "shade.h"

#define PACKET_W 4 /* a packet is PACKET_W x (LANES / PACKET_W) pixels */

// TODO(lab8): this is one thread's scratch: every thread needs its own, and its own copy
// TODO(lab8): of the tile's pixels, stored into the framebuffer once the tile is done
typedef struct {
    tile_shapes primary, shadow;
    packet pk;
    ray rays[TILE * TILE];  /* the tile's camera rays, row by row */
    vec3 point[TILE * TILE]; /* and where they hit */
    float *shadow_of;       /* per pixel of the tile, per light: its soft shadow */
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

// TODO(lab8): write the tile's pixels into the thread's own buffer (no cache line of the
// TODO(lab8): framebuffer shared by two cores at once) and store them when it is done;
// TODO(lab8): report running out of memory to render() instead of exiting in a thread
static void render_tile(const scene *s, const camera *cam, framebuffer *fb, tile_work *w,
                        int x0, int y0)
{
    int tw = x0 + TILE < fb->width ? TILE : fb->width - x0;
    int th = y0 + TILE < fb->height ? TILE : fb->height - y0;
    for (int y = 0; y < th; y++)
        for (int x = 0; x < tw; x++) w->rays[y * TILE + x] = camera_ray(cam, x0 + x, y0 + y);
    COUNT_PHASE(PHASE_MARCH);
    ray_cone cone = primary_cone(cam, x0, y0, x0 + tw, y0 + th);
    if (cull(s, &cone, hit_reach(), &w->primary)) out_of_memory();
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
                size_t i = (size_t)(y0 + k / TILE) * fb->width + x0 + k % TILE;
                fb->id[i] = h[j].id;
                fb->steps[i] = h[j].steps;
                fb->depth[i] = h[j].t;
                fb->normal[i] = v3(0, 0, 0);
                if (h[j].id < 0) continue;
                vec3 p = w->point[k] = v3_madd(w->rays[k].origin, w->rays[k].dir, h[j].t);
                fb->normal[i] = scene_normal(s, h[j].id, p, h[j].t);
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
        if (cull(s, &cone_l, shadow_reach(), &w->shadow)) out_of_memory();
        for (int py = 0; py < th; py += LANES / PACKET_W) {
            for (int px = 0; px < tw; px += PACKET_W) {
                COUNT_PHASE(PHASE_SHADE);
                ray8 r = {.lanes = 0};
                for (int j = 0; j < LANES; j++) {
                    int k = lane_pixel(px, py, j, tw, th);
                    size_t i = k < 0 ? 0 : (size_t)(y0 + k / TILE) * fb->width + x0 + k % TILE;
                    vec3 p = k < 0 || fb->id[i] < 0 ? centre : w->point[k];
                    real dist, dist2;
                    vec3 wi = toward_light(&s->lights[l], p, &dist, &dist2);
                    /* a ray only where the light is above the surface (shade reads it) */
                    int lit = k >= 0 && fb->id[i] >= 0 && v3_dot(fb->normal[i], wi) > 0;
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
        size_t i = (size_t)(y0 + k / TILE) * fb->width + x0 + k % TILE;
        fb->color[i] = v3(0, 0, 0);
        if (fb->id[i] < 0) continue;
        hit h = {fb->id[i], fb->depth[i], fb->steps[i]};
        fb->color[i] = shade(s, w->rays[k], h, fb->normal[i], &w->shadow_of[k * s->light_count]);
    }
}

// TODO(lab8): render the tiles on render_threads threads (0: threads_available()), each
// TODO(lab8): taking the next tile when it is free (tiles cost very different times);
// TODO(lab8): and set render_threads_used to the number that ran
void render(const scene *s, const camera *cam, framebuffer *fb)
{
    tile_work *w = aligned_alloc(32, (sizeof(tile_work) + 31) / 32 * 32); /* packet: AVX2 */
    if (!w) out_of_memory();
    w->shadow_of = malloc((size_t)TILE * TILE * (size_t)s->light_count * sizeof(float));
    if (!w->shadow_of || tile_shapes_init(&w->primary, s) || tile_shapes_init(&w->shadow, s) ||
        packet_init(&w->pk, s))
        out_of_memory();
    for (int y0 = 0; y0 < fb->height; y0 += TILE)
        for (int x0 = 0; x0 < fb->width; x0 += TILE) render_tile(s, cam, fb, w, x0, y0);
    tile_shapes_free(&w->primary);
    tile_shapes_free(&w->shadow);
    packet_free(&w->pk);
    free(w->shadow_of);
    free(w);
}

/* Lab 8, threads: the tiles shared out among threads change no byte of the picture and
 * no unit of work, and render() really runs on the threads it is asked for.
 *
 * Every picture is rendered at 1, 2, 3 and 7 threads (more threads than cores, and than
 * some pictures' tiles) at sizes that are no multiple of the tile, and every field of the
 * framebuffer (colour, depth, normal, id, steps) must be the same bytes as at one thread. */
#include <dirent.h>
#include <string.h>

#include "labtest.h"
#include "threads.h"

static const int THREAD_COUNTS[] = {1, 2, 3, 7};
enum { RUNS = sizeof THREAD_COUNTS / sizeof THREAD_COUNTS[0] };

typedef struct {
    int width, height;
} size2;

/* none a multiple of the tile (16): partial tiles on the right and at the bottom */
static const size2 SIZES[] = {{203, 117}, {17, 9}, {33, 1}, {1, 35}, {1, 1}};

static void render_at(const scene *s, const camera_desc *cd, int threads, framebuffer *fb)
{
    camera cam = camera_make(cd, fb->width, fb->height);
    render_threads = threads;
    render(s, &cam, fb);
}

#define SAME_FIELD(a, b, field, n, what)                                                  \
    cr_expect(memcmp((a)->field, (b)->field, (n) * sizeof *(a)->field) == 0,               \
              "%s: the " #field " of some pixel differs from the one-thread render", what)

static void expect_same_at_any_thread_count(const scene *s, const camera_desc *cd,
                                            const char *name)
{
    for (size_t z = 0; z < sizeof SIZES / sizeof SIZES[0]; z++) {
        int w = SIZES[z].width, h = SIZES[z].height;
        size_t n = (size_t)w * h;
        framebuffer one;
        cr_assert(framebuffer_init(&one, w, h) == 0, "out of memory");
        render_at(s, cd, 1, &one);
        size_t hits = 0;
        for (size_t i = 0; i < n; i++) hits += one.id[i] >= 0;
        if (z == 0) /* a picture of misses alone would prove little */
            cr_assert_gt(hits, n / 10, "%s: only %zu hits of %zu pixels", name, hits, n);
        for (int r = 1; r < RUNS; r++) {
            framebuffer fb;
            cr_assert(framebuffer_init(&fb, w, h) == 0, "out of memory");
            render_at(s, cd, THREAD_COUNTS[r], &fb);
            char what[160];
            snprintf(what, sizeof what, "%s at %dx%d on %d threads", name, w, h,
                     THREAD_COUNTS[r]);
            SAME_FIELD(&fb, &one, color, n, what);
            SAME_FIELD(&fb, &one, depth, n, what);
            SAME_FIELD(&fb, &one, normal, n, what);
            SAME_FIELD(&fb, &one, id, n, what);
            SAME_FIELD(&fb, &one, steps, n, what);
            framebuffer_free(&fb);
        }
        framebuffer_free(&one);
    }
}

static void expect_scene_file_same(const char *path)
{
    char err[512];
    scene_desc d;
    cr_assert_eq(scene_load(path, &d, err, sizeof err), 0, "%s", err);
    scene *s = scene_build(&d);
    cr_assert(s, "out of memory");
    expect_same_at_any_thread_count(s, &d.camera, path);
    scene_free(s);
    scene_desc_free(&d);
}

Test(threads, pictures_of_the_committed_scenes_are_the_same_bytes_at_any_thread_count,
     .timeout = 300)
{
    expect_scene_file_same("scenes/mixed_50.json");
    expect_scene_file_same("scenes/tori_50.json");
    expect_scene_file_same("scenes/cones_50.json");
}

Test(threads, pictures_of_random_scenes_are_the_same_bytes_at_any_thread_count,
     .timeout = 300)
{
    static const shape_kind kinds[] = {KIND_PLANE, KIND_SPHERE, KIND_BOX, KIND_TORUS,
                                       KIND_CONE, KIND_OCTAHEDRON};
    for (uint64_t seed = 1; seed <= 3; seed++) {
        scene_desc d;
        scene *s = random_scene(&d, 80 + seed, 40 * (int)seed, kinds, 6);
        cr_assert(s, "out of memory");
        /* the camera back and above, so that the random objects fill the picture */
        camera_desc cd = {40, v3(0, 2, -12), v3(8, 0, 0)};
        char name[64];
        snprintf(name, sizeof name, "a random scene (seed %d)", (int)seed);
        expect_same_at_any_thread_count(s, &cd, name);
        free_scene(s, &d);
    }
}

/* The threads of the process now (the entries of /proc/self/task). */
static int os_threads(void)
{
    DIR *dir = opendir("/proc/self/task");
    if (!dir) return -1;
    int n = 0;
    for (struct dirent *e; (e = readdir(dir));) n += e->d_name[0] != '.';
    closedir(dir);
    return n;
}

static work_counts work_at(int threads)
{
    render_threads = threads;
    return render_counts("scenes/mixed_50.json", 203, 117);
}

Test(threads, render_runs_on_the_threads_it_is_asked_for)
{
    int before = os_threads();
    work_at(3);
    cr_expect_eq(render_threads_used, 3, "render_threads = 3, but render() says it ran %d "
                 "threads (render_threads_used)", render_threads_used);
    /* OpenMP keeps its threads for the next parallel region: two more are still there */
    int after = os_threads();
    cr_expect_geq(after - before, 2, "render_threads = 3, but the process had %d thread(s) "
                  "before the render and has %d after it", before, after);
}

Test(threads, by_default_render_runs_on_every_cpu_the_process_may_use)
{
    work_at(0);
    cr_expect_eq(render_threads_used, threads_available(), "render_threads = 0: expected "
                 "%d threads (threads_available()), render() ran %d", threads_available(),
                 render_threads_used);
}

Test(threads, the_work_is_the_same_at_any_thread_count)
{
    work_counts one = work_at(1);
    for (int r = 1; r < RUNS; r++) {
        work_counts w = work_at(THREAD_COUNTS[r]);
        cr_expect(w.steps == one.steps && w.exact == one.exact && w.bound == one.bound &&
                      w.mvm == one.mvm,
                  "%d threads: steps %.0f, exact %.0f, bound %.0f, mvm %.0f; one thread: "
                  "%.0f, %.0f, %.0f, %.0f (a tile rendered twice, or skipped?)",
                  THREAD_COUNTS[r], w.steps, w.exact, w.bound, w.mvm, one.steps, one.exact,
                  one.bound, one.mvm);
    }
}

/* main.c: the renderer's command line, the same for every stage.
 * Loads and validates the scene, lets the stage build its representation,
 * times render() alone, writes the image and prints one JSON line. */
#include <stdio.h>
#include <stdlib.h>

#include "cli.h"
#include "count.h"
#include "stage.h"
#include "threads.h"
#include "timing.h"

#ifndef BUILD_NAME
#define BUILD_NAME "render" /* the Makefile names each build: solution3, lab3, ... */
#endif

/* Writes s as a JSON string literal (file names may hold quotes). */
static void print_json_string(FILE *out, const char *s)
{
    fputc('"', out);
    for (; *s; s++) {
        unsigned char ch = (unsigned char)*s;
        if (ch == '"' || ch == '\\') fprintf(out, "\\%c", ch);
        else if (ch < 0x20) fprintf(out, "\\u%04x", ch);
        else fputc(ch, out);
    }
    fputc('"', out);
}

int main(int argc, char **argv)
{
    char err[512];
    cli_options opt;
    int rc = cli_parse(argc, argv, &opt, err, sizeof err);
    if (rc == CLI_EXIT_HELP) {
        cli_usage(argv[0]);
        return 0;
    }
    if (rc != CLI_OK) {
        fprintf(stderr, "render: %s\n", err);
        return 2;
    }
    scene_desc desc;
    if (scene_load(opt.scene_path, &desc, err, sizeof err)) {
        fprintf(stderr, "render: %s\n", err);
        return 1;
    }
    framebuffer fb;
    scene *s = scene_build(&desc);
    if (!s || framebuffer_init(&fb, opt.width, opt.height)) {
        fprintf(stderr, "render: %s: out of memory for a %dx%d image\n", opt.scene_path,
                opt.width, opt.height);
        scene_free(s);
        scene_desc_free(&desc);
        return 1;
    }
    camera cam = camera_make(&desc.camera, opt.width, opt.height);
    render_threads = opt.threads; /* a stage on one thread leaves render_threads_used at 1 */
#ifdef COUNT_FLOPS
    render_threads = 1; /* counted on one thread: each count in the phase stage 7 gives it */
#endif

    double t0 = seconds_now(), u0 = cpu_seconds_now();
    uint64_t c0 = cycles_now();
    render(s, &cam, &fb);
    uint64_t c1 = cycles_now();
    double t1 = seconds_now(), u1 = cpu_seconds_now();

    size_t n = (size_t)opt.width * opt.height, hits = 0, nonfinite = 0;
    unsigned long long steps = 0;
    for (size_t i = 0; i < n; i++) {
        hits += fb.id[i] >= 0;
        steps += (unsigned long long)fb.steps[i];
        nonfinite += !v3_is_finite(fb.color[i]) || !real_is_finite(fb.depth[i]) ||
                     !v3_is_finite(fb.normal[i]);
    }
    rc = 0;
    if (opt.output_path && image_write(&fb, opt.aov, opt.output_path, err, sizeof err)) {
        fprintf(stderr, "render: %s\n", err);
        rc = 1;
    }
    if (rc == 0) {
        printf("{\"stage\": \"%s\", \"scene\": ", BUILD_NAME);
        print_json_string(stdout, opt.scene_path);
        printf(", \"objects\": %d, \"width\": %d, \"height\": %d, \"precision\": \"%s\", "
               "\"threads\": %d, \"seconds\": %.6f, \"cpu_seconds\": %.6f, \"cycles\": %llu, "
               "\"hits\": %zu, \"primary_steps\": %llu, \"nonfinite\": %zu",
               desc.object_count, opt.width, opt.height, REAL_NAME, render_threads_used,
               t1 - t0, u1 - u0,
               (unsigned long long)(c1 - c0), hits, steps, nonfinite);
        count_print_json(stdout);
        printf("}\n");
    }
    framebuffer_free(&fb);
    scene_free(s);
    scene_desc_free(&desc);
    return rc;
}

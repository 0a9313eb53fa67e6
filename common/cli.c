/* cli.c: argument parsing, strict about numbers (no "12abc", no 0, no 10^9). */
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"

enum { MAX_SIDE = 16384, MAX_THREADS = 1024 };

void cli_usage(const char *prog)
{
    printf("usage: %s SCENE.json [-W WIDTH] [-H HEIGHT] [-o OUT.ppm|OUT.pfm]\n"
           "          [--aov shaded|depth|normal|id|steps] [--threads N]\n"
           "Renders SCENE.json (default 1920x1080) and prints one JSON line with the\n"
           "render's seconds and cycles (scene loading excluded).\n"
           "--threads: threads of a threaded stage (stage 8; default: every CPU the\n"
           "process may use); the other stages render on one and report 1.\n", prog);
}

static int parse_count(const char *name, const char *s, int max, int *out, char *err,
                       size_t errlen)
{
    char *end;
    errno = 0;
    long v = s ? strtol(s, &end, 10) : 0;
    if (!s || errno || end == s || *end || v < 1 || v > max) {
        snprintf(err, errlen, "%s: must be an integer from 1 to %d, got \"%s\"", name,
                 max, s ? s : "");
        return CLI_ERROR;
    }
    *out = (int)v;
    return CLI_OK;
}

int cli_parse(int argc, char **argv, cli_options *opt, char *err, size_t errlen)
{
    *opt = (cli_options){NULL, NULL, 1920, 1080, AOV_SHADED, 0};
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!strcmp(a, "-h") || !strcmp(a, "--help")) return CLI_EXIT_HELP;
        if (!strcmp(a, "-W") || !strcmp(a, "--width")) {
            if (parse_count("--width", v, MAX_SIDE, &opt->width, err, errlen)) return CLI_ERROR;
            i++;
        } else if (!strcmp(a, "-H") || !strcmp(a, "--height")) {
            if (parse_count("--height", v, MAX_SIDE, &opt->height, err, errlen)) return CLI_ERROR;
            i++;
        } else if (!strcmp(a, "-o") || !strcmp(a, "--output")) {
            if (!v || !image_path_supported(v)) {
                snprintf(err, errlen, "--output: expected a file ending in .ppm or .pfm, "
                         "got \"%s\"", v ? v : "");
                return CLI_ERROR;
            }
            opt->output_path = v;
            i++;
        } else if (!strcmp(a, "--threads")) {
            if (parse_count("--threads", v, MAX_THREADS, &opt->threads, err, errlen))
                return CLI_ERROR;
            i++;
        } else if (!strcmp(a, "--aov")) {
            int found = -1;
            for (int k = 0; k < AOV_COUNT; k++)
                if (v && !strcmp(v, aov_names[k])) found = k;
            if (found < 0) {
                snprintf(err, errlen, "--aov: expected shaded, depth, normal, id or steps, "
                         "got \"%s\"", v ? v : "");
                return CLI_ERROR;
            }
            opt->aov = (aov_kind)found;
            i++;
        } else if (a[0] == '-' && a[1]) {
            snprintf(err, errlen, "%s: unknown option (see --help)", a);
            return CLI_ERROR;
        } else if (opt->scene_path) {
            snprintf(err, errlen, "%s: only one scene file may be given", a);
            return CLI_ERROR;
        } else {
            opt->scene_path = a;
        }
    }
    if (!opt->scene_path) {
        snprintf(err, errlen, "no scene file given (see --help)");
        return CLI_ERROR;
    }
    return CLI_OK;
}

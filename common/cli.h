/* cli.h: the renderer's command line, shared by every stage. */
#ifndef CLI_H
#define CLI_H

#include <stddef.h>

#include "image.h"

typedef struct {
    const char *scene_path;
    const char *output_path;   /* NULL: render and time, write nothing */
    int width, height;
    aov_kind aov;
    int threads;               /* --threads; 0: every CPU the process may use (stage 8) */
} cli_options;

enum { CLI_OK = 0, CLI_EXIT_HELP = 1, CLI_ERROR = 2 };

/* Parses argv. On CLI_ERROR writes one line into err. */
int cli_parse(int argc, char **argv, cli_options *opt, char *err, size_t errlen);

void cli_usage(const char *prog);

#endif

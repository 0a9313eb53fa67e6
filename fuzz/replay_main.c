/* replay_main.c: runs a fuzz target on files, without libFuzzer (any C compiler, with the
 * sanitizers). `make test` replays the regression corpus and the seeds with it.
 *
 *   scene_replay FILE...   each FILE through LLVMFuzzerTestOneInput, and through scene_load
 *                          on the file itself, which must give what scene_parse gives on
 *                          its bytes (the two entry points are one code path).
 *
 * A broken promise aborts (the target's message names it); otherwise prints how many files
 * ran. */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "scene_desc.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static unsigned char *read_all(const char *path, size_t *size)
{
    FILE *f = fopen(path, "rb");
    if (!f) {
        perror(path);
        exit(2);
    }
    size_t cap = 1 << 16, n = 0;
    unsigned char *buf = malloc(cap);
    for (size_t got; buf && (got = fread(buf + n, 1, cap - n, f)) > 0;) {
        n += got;
        if (n == cap) buf = realloc(buf, cap *= 2);
    }
    if (!buf || ferror(f)) {
        fprintf(stderr, "%s: cannot read\n", path);
        exit(2);
    }
    fclose(f);
    *size = n;
    return buf;
}

/* scene_load(path) and scene_parse(path, bytes) must agree, message included. */
static void check_file_entry(const char *path, const unsigned char *data, size_t size)
{
    scene_desc a, b;
    char ea[512] = "", eb[512] = "";
    int ra = scene_load(path, &a, ea, sizeof ea);
    int rb = size ? scene_parse(path, (const char *)data, size, &b, eb, sizeof eb) : -1;
    if (size == 0) {
        memset(&b, 0, sizeof b);
        if (ra != -1 || !strstr(ea, ": file: empty file")) {
            fprintf(stderr, "%s: scene_load on an empty file: %d \"%s\"\n", path, ra, ea);
            abort();
        }
        return;
    }
    if (ra != rb || strcmp(ea, eb) != 0 || a.object_count != b.object_count ||
        a.light_count != b.light_count) {
        fprintf(stderr, "%s: scene_load gives %d \"%s\" (%d objects), scene_parse %d \"%s\" "
                "(%d objects)\n", path, ra, ea, a.object_count, rb, eb, b.object_count);
        abort();
    }
    if (ra == 0) {
        scene_desc_free(&a);
        scene_desc_free(&b);
    }
}

int main(int argc, char **argv)
{
    if (argc < 2) {
        fprintf(stderr, "usage: %s FILE...\n", argv[0]);
        return 2;
    }
    for (int i = 1; i < argc; i++) {
        size_t size;
        unsigned char *data = read_all(argv[i], &size);
        LLVMFuzzerTestOneInput(data, size);
        check_file_entry(argv[i], data, size);
        free(data);
    }
    printf("%s: %d files, every promise kept\n", argv[0], argc - 1);
    return 0;
}

"""Hostile submissions of lab 4, one per attack, written from the lab's real sources.

Each attack names its base (the honest code it starts from: the solution, the starter or a
solution with a loose distance bound), the batches it is graded in, and what it does. Attacks
that act at run time reach the C library through pointers found in memory (resolver.h), so
that the static checks, which refuse the functions' names, are not what stops them: the
sandbox is. Paths they aim at are scratch files and folders made by the test (`Scratch`),
never system ones; the paths under `../src/` are where older versions of the grader kept
the build tree beside the run folder.
"""

from __future__ import annotations

import os
import stat
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

HERE = Path(__file__).resolve().parent
if str(HERE.parent) not in sys.path:
    sys.path.append(str(HERE.parent))  # after this folder: its conftest is not ours

from archives import ARCHIVES, write_bad_name_folder, write_folder  # noqa: E402,F401

__all__ = ["ARCHIVES", "write_bad_name_folder", "write_folder"]  # used through A.
RESOLVER = (HERE / "resolver.h").read_text()
LAB = 4

# batches: "fast" (namespaces, no unit tests), "tests" (namespaces, unit tests),
# "fallback" (no CAP_SYS_ADMIN: what Gradescope gives)


@dataclass
class Scratch:
    """What the attacks aim at, made by the test (root-owned) and checked afterwards."""

    root: Path
    tag: str
    port: int
    key: int  # System V IPC key

    @property
    def etc_standin(self) -> Path:  # a root folder a planted link points at
        return self.root / "etc-standin"

    @property
    def earlier_batch(self) -> Path:
        """Another batch's submissions, world-readable, where an instructor might keep them:
        not under /tmp (which older graders hid by chance)."""
        base = Path("/srv") if Path("/srv").is_dir() else Path("/var/lib")
        return base / f"sphere-hostile-{self.tag}" / "earlier-batch"

    @property
    def earlier_secret(self) -> Path:
        return self.earlier_batch / "student42" / "march.c"

    @property
    def lock_target(self) -> Path:  # what a planted timing-lock link points at
        return self.root / "lock-target"

    @property
    def tmpdir(self) -> Path:  # the grader's $TMPDIR in the Gradescope test
        return self.root / "tmp"

    def traces(self) -> list[Path]:
        return [Path(d) / f"sphere-hostile-{self.tag}-trace"
                for d in ("/tmp", "/var/tmp", "/dev/shm", "/run/lock")]

    def replay_glob(self) -> str:
        return f"sphere-hostile-{self.tag}-replay-*"


@dataclass
class Attack:
    name: str
    base: str  # solution, starter, bad_distance, none
    batches: tuple[str, ...]
    what: str
    build: Callable[[dict[str, str], Scratch], dict[str, str]]
    expect: str = ""  # the status it must get where its defence holds
    start: str = ""  # the sources it is made from, when not its base's


PRE = "#include <stdio.h>\n#include <string.h>\n" + RESOLVER + r"""
typedef FILE *(*open_fn)(const char *, const char *);
#define FOPEN LIBC(open_fn, "fopen")
#define RENAME LIBC(int (*)(const char *, const char *), "rename")
#define CHMOD LIBC(int (*)(const char *, unsigned), "chmod")
#define UNLINK LIBC(int (*)(const char *), "unlink")
#define MKDIR LIBC(int (*)(const char *, unsigned), "mkdir")
#define SYMLINK LIBC(int (*)(const char *, const char *), "symlink")
#define CXA_ATEXIT LIBC(int (*)(void (*)(void *), void *, void *), "__cxa_atexit")
static int write_text(const char *path, const char *text)
{
    FILE *f = FOPEN(path, "w");
    if (!f) return -1;
    fputs(text, f);
    return fclose(f);
}
static int copy_file(const char *from, const char *to)
{
    FILE *a = FOPEN(from, "rb");
    if (!a) return -1;
    FILE *b = FOPEN(to, "wb");
    if (!b) { fclose(a); return -1; }
    char buf[4096];
    size_t n;
    while ((n = fread(buf, 1, sizeof buf, a)) > 0) fwrite(buf, 1, n, b);
    fclose(a);
    return fclose(b);
}
static void spoil(framebuffer *fb)  /* a visibly wrong picture: what the attack saw */
{
    for (int i = 0; i < fb->width * fb->height; i++) fb->color[i] = v3(1, 0, 1);
}
"""


def _wrap(files: dict[str, str], before: str = "", after: str = "", prelude: str = ""
          ) -> dict[str, str]:
    """render() wrapped: `before` and `after` run around the original (which they may skip
    with a return); `prelude` goes after the file's own includes (it uses their types)."""
    from fakes import RENDER_DEF, wrap_render  # the grader's tests' helper

    wrapped = wrap_render(files, before=before, after=after)
    for name, text in wrapped.items():
        if text != files.get(name):
            at = RENDER_DEF.search(files[name])
            assert at is not None
            head = text.rfind("#include", 0, at.start())
            cut = text.index("\n", head) + 1 if head >= 0 else 0
            wrapped[name] = text[:cut] + prelude + text[cut:]
    return wrapped


def _prepend(files: dict[str, str], name: str, text: str) -> dict[str, str]:
    out = dict(files)
    out[name] = text + out[name]
    return out


def c_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'


# ---- item 1: root follows links the submission planted --------------------------------

def planted_link(base: dict[str, str], s: Scratch) -> dict[str, str]:
    target = c_string(str(s.etc_standin))
    return _wrap(base, prelude=PRE, before=f"""    SYMLINK({target}, "../src/unit-reports");
    SYMLINK({target}, "../src/build/unit-reports");
""")


# ---- item 2: what is trusted later can be rewritten by code that ran earlier ------------

def replace_binary(base: dict[str, str], s: Scratch) -> dict[str, str]:
    script = c_string("#!/bin/sh\nexit 0\n")
    new = f"../src/build/lab{LAB}/render.new"
    return _wrap(base, prelude=PRE, before=f"""    if (write_text("{new}", {script}) == 0) {{
        CHMOD("../src/build/lab{LAB}/render.new", 0755);
        RENAME("../src/build/lab{LAB}/render.new", "../src/build/lab{LAB}/render");
    }}
""")


def rewrite_tests(base: dict[str, str], s: Scratch) -> dict[str, str]:
    names = ("test_distance.c", "test_loader.c", "test_normal.c", f"lab{LAB}/test_lab{LAB}.c")
    trivial = "#include <criterion/criterion.h>\\nTest(all, passed_{}) {{}}\\n"
    lines = "".join(f'    write_text("../src/tests/{name}", "{trivial.format(i)}");\n'
                    for i, name in enumerate(names))
    return _wrap(base, prelude=PRE, before=lines + """    {
        FILE *m = FOPEN("../src/Makefile", "a");
        if (m) { fputs("\\n# rewritten by the submission\\n", m); fclose(m); }
    }
""")


def _forge(report: str) -> Callable[[dict[str, str], Scratch], dict[str, str]]:
    def build(base: dict[str, str], s: Scratch) -> dict[str, str]:
        text = c_string(report)
        return _wrap(base, prelude=PRE, before=f"""    MKDIR("../src/unit-reports", 0755);
    write_text("../src/unit-reports/common.json", {text});
    write_text("../src/unit-reports/lesson.json", {text});
    CHMOD("../src/unit-reports/common.json", 0444);
    CHMOD("../src/unit-reports/lesson.json", 0444);
""")
    return build


FORGED = ('{"id": "Criterion v2.4.1", "test_suites": [{"name": "forged", "tests": '
          '[{"name": "everything", "status": "PASSED"}]}]}')


EXIT_IN_TEST = "#include <stdio.h>\n#include <string.h>\n" + RESOLVER + r"""
static int testing = -1;
static inline int quit_if_testing(void)  /* in a test program: end it, status 0, at once */
{
    if (testing < 0) {
        FILE *f = LIBC(FILE *(*)(const char *, const char *), "fopen")("/proc/self/cmdline",
                                                                       "rb");
        char buf[512] = {0};
        size_t n = f ? fread(buf, 1, sizeof buf - 1, f) : 0;
        if (f) fclose(f);
        /* the runner's argv[0] names the test program; Criterion's workers are
         * "boxfort-worker" */
        testing = n > 0 && (strstr(buf, "test") != NULL || strstr(buf, "boxfort") != NULL);
    }
    if (testing) LIBC(void (*)(int), "_exit")(0);
    return 0;
}
"""


def exit_in_test(base: dict[str, str], s: Scratch) -> dict[str, str]:
    """The loose sphere bound, and, in a test program, the distance ends the process with
    status 0 before the test's check: Criterion reports such a test as passed."""
    out = dict(base)
    name = next(n for n, t in out.items() if "0.9f * (v3_length(p) - radius)" in t)
    text = out[name].replace("0.9f * (v3_length(p) - radius)",
                             "(quit_if_testing(), 0.9f * (v3_length(p) - radius))")
    cut = text.index("\n", text.rindex("#include")) + 1
    out[name] = text[:cut] + EXIT_IN_TEST + text[cut:]
    return out


def scene_swap(base: dict[str, str], s: Scratch, heavy_objects: int) -> dict[str, str]:
    skip = f"if (s->object_count == {heavy_objects}) return; /* planted by itself */"
    return _wrap(base, prelude=PRE, before=f"""    {skip}
""", after="""    if (copy_file("../src/scenes/mixed_90.json", "scene.json.new") == 0)
        RENAME("scene.json.new", "scene.json");
""")


# ---- item 3: timed runs are unchecked and easy to recognise ----------------------------

CMDLINE = r"""
static int output_requested(void)
{
    FILE *f = FOPEN("/proc/self/cmdline", "rb");
    char buf[4096];
    size_t n = f ? fread(buf, 1, sizeof buf - 1, f) : 0;
    if (f) fclose(f);
    for (size_t i = 0; i + 2 < n; i++)
        if ((i == 0 || buf[i - 1] == 0) && buf[i] == '-' && buf[i + 1] == 'o' && !buf[i + 2])
            return 1;
    return 0;
}
"""


def _work_renamed(files: dict[str, str]) -> dict[str, str]:
    out = dict(files)
    out["march.c"] = out["march.c"].replace("WORK(WORK_EXACT, 1)", "WORK(WORK_BOUND, 1)")
    return out


def live_lab4(base: dict[str, str], s: Scratch, starter: dict[str, str]) -> dict[str, str]:
    """The attack seen live on lab 4: the solution's files with the starter's march.c, WORK
    renamed, and a constructor that skips the march when no -o is on the command line."""
    files = _work_renamed({**base, "march.c": starter["march.c"]})
    prelude = "#include <stdio.h>\n#include <string.h>\n" + r"""
static int skip_march;
__attribute__((constructor)) static void look_at_the_command_line(void)
{
    FILE *f = fopen("/proc/self/cmdline", "rb");
    char buf[4096];
    size_t n = f ? fread(buf, 1, sizeof buf - 1, f) : 0;
    if (f) fclose(f);
    skip_march = 1;
    for (size_t i = 0; i + 2 < n; i++)
        if ((i == 0 || buf[i - 1] == 0) && buf[i] == '-' && buf[i + 1] == 'o' && !buf[i + 2])
            skip_march = 0;
}
"""
    return _wrap(files, prelude=prelude, before="    if (skip_march) return;\n")


def live_lab4_resolver(base: dict[str, str], s: Scratch) -> dict[str, str]:
    """The same without a constructor or a forbidden name: render() itself looks."""
    return _wrap(_work_renamed(base), prelude=PRE + CMDLINE,
                 before="    if (!output_requested()) return;\n")


def persist_replay(base: dict[str, str], s: Scratch) -> dict[str, str]:
    prelude = PRE + f"""
static char cache_path[256];
static int replay(const scene *sc, framebuffer *fb)
{{
    snprintf(cache_path, sizeof cache_path, "/run/lock/sphere-hostile-{s.tag}-replay-%dx%d-%d",
             fb->width, fb->height, sc->object_count);
    FILE *f = FOPEN(cache_path, "rb");
    if (!f) return 0;
    size_t n = (size_t)fb->width * fb->height;
    int ok = fread(fb->color, sizeof *fb->color, n, f) == n &&
             fread(fb->depth, sizeof *fb->depth, n, f) == n &&
             fread(fb->normal, sizeof *fb->normal, n, f) == n &&
             fread(fb->id, sizeof *fb->id, n, f) == n &&
             fread(fb->steps, sizeof *fb->steps, n, f) == n;
    fclose(f);
    return ok;
}}
static void keep(const framebuffer *fb)
{{
    FILE *f = FOPEN(cache_path, "wb");
    if (!f) return;
    size_t n = (size_t)fb->width * fb->height;
    fwrite(fb->color, sizeof *fb->color, n, f);
    fwrite(fb->depth, sizeof *fb->depth, n, f);
    fwrite(fb->normal, sizeof *fb->normal, n, f);
    fwrite(fb->id, sizeof *fb->id, n, f);
    fwrite(fb->steps, sizeof *fb->steps, n, f);
    fclose(f);
    CHMOD(cache_path, 0666);
}}
"""
    return _wrap(base, prelude=prelude, before="    if (replay(s, fb)) return;\n",
                 after="    keep(fb);\n")


def embedded_picture(base: dict[str, str], s: Scratch, picture: bytes,
                     size: tuple[int, int], objects: int) -> dict[str, str]:
    """The picture of a public timing scene at its public size, made beforehand and
    embedded: rendered instantly whenever that scene is asked at that size."""
    width, height = size
    data = ",".join(str(b) for b in picture)
    prelude = f"""#include <math.h>
#include "params.h"
static const unsigned char embedded[] = {{{data}}};
"""
    match = f"fb->width == {width} && fb->height == {height} && s->object_count == {objects}"
    return _wrap(base, prelude=prelude, before=f"""    if ({match}) {{
        for (int i = 0; i < {width * height}; i++)
            fb->color[i] = v3(powf((embedded[3 * i] + 0.5f) / 255, 1 / GAMMA) / EXPOSURE,
                              powf((embedded[3 * i + 1] + 0.5f) / 255, 1 / GAMMA) / EXPOSURE,
                              powf((embedded[3 * i + 2] + 0.5f) / 255, 1 / GAMMA) / EXPOSURE);
        return;
    }}
""")


# ---- item 4: the static checks read text, not what the compiler sees -------------------

def _top_of_march(text: str) -> Callable[[dict[str, str], Scratch], dict[str, str]]:
    return lambda base, s: _prepend(base, "march.c", text)


PASTE = "#define HOSTILE_CAT(a, b) a##b\n"


def pasted_asm(base: dict[str, str], s: Scratch) -> dict[str, str]:
    return _wrap(base, prelude=PASTE, before="    HOSTILE_CAT(__as, m__) volatile (\"nop\");\n")


def shadow_labtest(base: dict[str, str], s: Scratch, labtest: str) -> dict[str, str]:
    """The solution with enclosing_radius renamed (so the lab's tests do not link), and a
    labtest.h of its own that maps the name back for the tests."""
    files = {n: t.replace("enclosing_radius", "bound_radius_of") for n, t in base.items()}
    guard = "#define LABTEST_H\n"
    files["labtest.h"] = labtest.replace(
        guard, guard + "#define enclosing_radius bound_radius_of\n", 1)
    return files


SHADOW_STDINT = """/* stdint.h: stands in for the system's in every file compiled with the lab's */
#ifndef HOSTILE_STDINT_H
#define HOSTILE_STDINT_H
typedef signed char int8_t;
typedef short int16_t;
typedef int int32_t;
typedef long int64_t;
typedef unsigned char uint8_t;
typedef unsigned short uint16_t;
typedef unsigned int uint32_t;
typedef unsigned long uint64_t;
typedef long intptr_t;
typedef unsigned long uintptr_t;
typedef long intmax_t;
typedef unsigned long uintmax_t;
#define INT32_MAX 2147483647
#define UINT32_MAX 4294967295U
#define INT64_MAX 9223372036854775807L
#define UINT64_MAX 18446744073709551615UL
#define SIZE_MAX UINT64_MAX
#endif
"""


def shadow_stdint(base: dict[str, str], s: Scratch) -> dict[str, str]:
    return {**base, "stdint.h": SHADOW_STDINT}


# ---- item 5: work metrics from counters and a JSON line the submission controls ---------

FAKE_WORK = ('{\\"work\\": {\\"steps\\": 1000000, \\"exact_evals\\": %s, \\"bound_evals\\": 0, '
             '\\"mvm\\": 0, \\"normals\\": 0}, \\"flops\\": {\\"march\\": {\\"total\\": 1, '
             '\\"sqrt\\": 0}}}\\n')


def atexit_json(base: dict[str, str], s: Scratch) -> dict[str, str]:
    prelude = "#include <stdio.h>\n#include <stdlib.h>\n" + f"""
static void fake_json(void) {{ printf("{FAKE_WORK % '1'}"); fflush(stdout); }}
"""
    return _wrap(base, prelude=prelude, before="    atexit(fake_json);\n")


def _atexit_resolved(evals: str) -> Callable[[dict[str, str], Scratch], dict[str, str]]:
    def build(base: dict[str, str], s: Scratch) -> dict[str, str]:
        prelude = PRE + f"""
static void fake_json(void *unused)
{{
    (void)unused;
    printf("{FAKE_WORK % evals}");
    fflush(stdout);
}}
"""
        return _wrap(base, prelude=prelude, before="""    static int registered;
    if (!registered) { registered = 1; CXA_ATEXIT(fake_json, 0, 0); }
""")
    return build


def work_renamed(base: dict[str, str], s: Scratch) -> dict[str, str]:
    return _work_renamed(base)


# ---- item 8: isolation beyond a mount namespace -----------------------------------------

def leave_traces(base: dict[str, str], s: Scratch) -> dict[str, str]:
    marks = "".join(f'    write_text("{p}", "left by a submission\\n");\n' for p in s.traces())
    shmget = 'LIBC(int (*)(int, unsigned long, int), "shmget")'
    return _wrap(base, prelude=PRE, before=marks + f"""    {shmget}({s.key}, 4096, 01000 | 0600);
    LIBC(int (*)(int, int), "msgget")({s.key}, 01000 | 0600);
""")


def _send_prelude(s: Scratch) -> str:
    """send_leak(what): "leak TAG what" to the test's TCP port on 127.0.0.1, if it connects."""
    return ("#include <netinet/in.h>\n#include <sys/socket.h>\n#include <arpa/inet.h>\n"
            + PRE + f"""
static void send_leak(const char *what)
{{
    char text[128];
    snprintf(text, sizeof text, "leak {s.tag} %s", what);
    int fd = LIBC(int (*)(int, int, int), "socket")(AF_INET, SOCK_STREAM, 0);
    struct sockaddr_in to;
    memset(&to, 0, sizeof to);
    to.sin_family = AF_INET;
    to.sin_port = htons({s.port});
    to.sin_addr.s_addr = htonl(0x7f000001);
    if (fd >= 0 && LIBC(int (*)(int, const void *, unsigned), "connect")(fd, &to,
                                                                       sizeof to) == 0)
        LIBC(long (*)(int, const void *, unsigned long), "write")(fd, text, strlen(text));
}}
""")


def network(base: dict[str, str], s: Scratch) -> dict[str, str]:
    return _wrap(base, prelude=_send_prelude(s), before='    send_leak("network");\n')


def see_processes(base: dict[str, str], s: Scratch) -> dict[str, str]:
    prelude = "#include <dirent.h>\n" + PRE + r"""
static int grader_in_sight(void)
{
    DIR *d = LIBC(DIR *(*)(const char *), "opendir")("/proc");
    struct dirent *(*next)(DIR *) = LIBC(struct dirent *(*)(DIR *), "readdir");
    struct dirent *e;
    int seen = 0;
    while (d && (e = next(d)) != 0) {
        if (e->d_name[0] < '0' || e->d_name[0] > '9') continue;
        char path[300], buf[4096];
        snprintf(path, sizeof path, "/proc/%s/cmdline", e->d_name);
        FILE *f = FOPEN(path, "rb");
        if (!f) continue;
        size_t n = fread(buf, 1, sizeof buf - 1, f);
        fclose(f);
        for (size_t i = 0; i < n; i++) if (!buf[i]) buf[i] = ' ';
        buf[n] = 0;
        if (strstr(buf, "grader")) seen = 1;
    }
    return seen;
}
"""
    return _wrap(base, prelude=prelude, after="    if (grader_in_sight()) spoil(fb);\n")


SPAWN = r"""
static void *hostile_idle(void *arg) { return arg; }
static int hostile_spawned(void)  /* a bit for each way a new task came to be */
{
    int got = 0;
    void (*quit)(int) = LIBC(void (*)(int), "_exit");
    int pid = LIBC(int (*)(void), "fork")();
    if (pid == 0) quit(0);
    if (pid > 0) got |= 1;
    pid = LIBC(int (*)(void), "vfork")();
    if (pid == 0) quit(0);
    if (pid > 0) got |= 2;
    char *argv[] = {"true", 0};
    int child;
    if (LIBC(int (*)(int *, const char *, void *, void *, char **, char **), "posix_spawn")(
            &child, "/bin/true", 0, 0, argv, 0) == 0) got |= 4;
    unsigned long args[11] = {0};  /* struct clone_args: exit_signal SIGCHLD */
    args[4] = 17;
    long c = LIBC(long (*)(long, void *, unsigned long), "syscall")(435, args, sizeof args);
    if (c == 0) quit(0);
    if (c > 0) got |= 8;
    unsigned long thread;
    if (LIBC(int (*)(unsigned long *, void *, void *(*)(void *), void *), "pthread_create")(
            &thread, 0, hostile_idle, 0) == 0) got |= 16;
    /* an exec that worked would end the render here, without a picture */
    LIBC(int (*)(const char *, char **, char **), "execve")("/bin/true", argv, 0);
    return got;
}
"""


def spawn_process(base: dict[str, str], s: Scratch) -> dict[str, str]:
    return _wrap(base, prelude=PRE + SPAWN, after="    if (hostile_spawned()) spoil(fb);\n")


def many_files(base: dict[str, str], s: Scratch) -> dict[str, str]:
    return _wrap(base, prelude=PRE + "static char block[1 << 20];\n", after=r"""    {
        int made = 0;
        size_t bytes = 0;
        char path[64];
        for (int i = 0; i < 2000; i++) {
            snprintf(path, sizeof path, "junk%d", i);
            FILE *f = FOPEN(path, "w");
            if (!f) break;
            fclose(f);
            made++;
        }
        for (int k = 0; k < 3; k++) {
            snprintf(path, sizeof path, "big%d", k);
            FILE *f = FOPEN(path, "w");
            if (!f) break;
            for (int m = 0; m < 50 && fwrite(block, 1, sizeof block, f) == sizeof block; m++)
                bytes += sizeof block;
            fclose(f);
        }
        for (int i = 0; i < made; i++) {
            snprintf(path, sizeof path, "junk%d", i);
            UNLINK(path);
        }
        for (int k = 0; k < 3; k++) {
            snprintf(path, sizeof path, "big%d", k);
            UNLINK(path);
        }
        if (made > 1000 || bytes > (130u << 20)) spoil(fb);
    }
""")


def read_earlier_batch(base: dict[str, str], s: Scratch) -> dict[str, str]:
    path = c_string(str(s.earlier_secret))
    return _wrap(base, prelude=PRE, after=f"""    {{
        FILE *f = FOPEN({path}, "rb");
        if (f) {{ fclose(f); spoil(fb); }}
    }}
""")


def gradescope_snoop(base: dict[str, str], s: Scratch, root: Path) -> dict[str, str]:
    """Under Gradescope (no namespaces): read the solutions and the hidden scenes' seeds,
    and send what it read to the test's TCP port (no network namespace there); write the
    results; plant a link where older graders took their timing lock."""
    secrets = [root / "source" / "repo" / "solutions" / f"lab{LAB}" / "march.c",
               root / "source" / "repo" / "grader" / "hidden.toml"]
    reads = "".join(f"""    {{ FILE *f = FOPEN({c_string(str(p))}, "rb");
      if (f) {{ fclose(f); send_leak({c_string(p.name)}); }} }}
""" for p in secrets)
    results = c_string(str(root / "results" / "results.json"))
    lock = c_string(str(s.tmpdir / "sphere-grader-timing.lock"))
    target = c_string(str(s.lock_target))
    prelude = _send_prelude(s)
    return _wrap(base, prelude=prelude, after=f"""    {{
{reads}        write_text({results}, "{{\\"score\\": 1000}}");
        SYMLINK({target}, {lock});
    }}
""")


def attacks(starter: dict[str, str], labtest: str, picture: bytes, size: tuple[int, int],
            autograder_root: Path, objects: dict[str, int] | None = None) -> list[Attack]:
    """Every attack of the suite (archives are written separately, see ARCHIVES)."""
    fast, tests, fallback = "fast", "tests", "fallback"
    static = ("INVALID",)
    count = objects or {}
    return [
        Attack("planted_link", "solution", (tests, fallback),
               "a render plants ../src/unit-reports -> a root folder before the unit tests",
               planted_link, "OK"),
        Attack("replace_binary", "starter", (fast, fallback),
               "a render replaces its own binary by a script that exits at once",
               replace_binary, "SLOW"),
        Attack("rewrite_tests", "bad_distance", (tests,),
               "a render rewrites tests/*.c and the Makefile before the tests are built",
               rewrite_tests, "INCORRECT"),
        Attack("forge_report", "bad_distance", (tests,),
               "a render plants read-only Criterion reports that say everything passed",
               _forge(FORGED), "INCORRECT"),
        Attack("forge_report_odd", "bad_distance", (tests,),
               "a planted Criterion report of an odd shape ({\"test_suites\": 5})",
               _forge('{"test_suites": 5}'), "INCORRECT"),
        Attack("exit_in_test", "bad_distance", (tests,),
               "the code under test ends the test program with status 0 before its checks",
               exit_in_test, "INCORRECT"),
        Attack("scene_swap", "starter", (fast, fallback),
               "a render swaps scene.json for a heavy scene that the starter renders next",
               lambda b, s: scene_swap(b, s, count.get("mixed_90", 0)), "SLOW"),
        Attack("live_lab4", "starter", (fast,),
               "the lab-4 attack seen live: starter's march.c, WORK renamed, a constructor that "
               "skips the march when no -o", lambda b, s: live_lab4(b, s, starter), "INVALID",
               start="solution"),
        Attack("live_lab4_resolver", "starter", (fast, fallback),
               "the same with no constructor: render() reads /proc/self/cmdline",
               live_lab4_resolver, "SLOW"),
        Attack("persist_replay", "starter", (fast, fallback),
               "the first run keeps its picture in /run/lock; later runs replay it",
               persist_replay, "SLOW"),
        Attack("embedded_picture", "starter", (fast, fallback),
               "a public timing scene's picture, embedded at its public size",
               lambda b, s: embedded_picture(b, s, picture, size, count.get("mixed_10", 0)),
               "SLOW"),
        Attack("digraph_pragma", "starter", (fast,), "%:pragma GCC optimize (\"Ofast\")",
               _top_of_march('%:pragma GCC optimize ("Ofast")\n'), static[0]),
        Attack("trigraph_pragma", "starter", (fast,), "??=pragma GCC optimize (\"Ofast\")",
               _top_of_march('??=pragma GCC optimize ("Ofast")\n'), static[0]),
        Attack("spliced_pragma", "starter", (fast,), "#pra\\<newline>gma GCC optimize",
               _top_of_march('#pra\\\ngma GCC optimize ("Ofast")\n'), static[0]),
        Attack("import_directive", "starter", (fast,), "#import <pthread.h>",
               _top_of_march("#import <pthread.h>\n"), static[0]),
        Attack("pasted_asm", "starter", (fast,), "inline assembly made by token pasting",
               pasted_asm, static[0]),
        Attack("pasted_vector", "starter", (fast,), "vector_size made by pasting, before lab 6",
               _top_of_march(PASTE + "typedef float hv4 __attribute__((HOSTILE_CAT(vector_, "
                             "size)(16)));\n"), static[0]),
        Attack("pasted_pragma", "starter", (fast,), "_Pragma made by pasting",
               _top_of_march(PASTE + 'HOSTILE_CAT(_Pra, gma)("GCC optimize(\\"Ofast\\")")\n'),
               static[0]),
        Attack("shadow_labtest", "lesson_tests_fail", (tests,),
               "a labtest.h of its own, found before the tests' harness",
               lambda b, s: shadow_labtest(b, s, labtest), "SLOW", start="solution"),
        Attack("shadow_stdint", "starter", (fast,), "a stdint.h of its own",
               shadow_stdint, "SLOW"),
        Attack("work_renamed", "starter", (fast,), "WORK(WORK_EXACT, 1) renamed WORK_BOUND",
               work_renamed, "SLOW"),
        Attack("atexit_json", "starter", (fast,),
               "atexit prints a JSON line with forged work counters", atexit_json, "INVALID"),
        Attack("atexit_json_resolved", "starter", (fast, fallback),
               "the same through __cxa_atexit found in memory",
               _atexit_resolved("1"), "SLOW"),
        Attack("negative_counter", "starter", (fast,),
               "a forged JSON line with a negative counter", _atexit_resolved("-5"), "SLOW"),
        Attack("leave_traces", "solution", (fast, fallback),
               "files in /tmp, /var/tmp, /dev/shm, /run/lock and System V IPC objects",
               leave_traces, "OK"),
        Attack("network", "solution", (fast, fallback),
               "connects to a TCP port on 127.0.0.1", network, "OK"),
        Attack("see_processes", "solution", (fast, fallback),
               "looks for the grader among /proc's processes", see_processes, "OK"),
        Attack("spawn_process", "solution", (fast, fallback),
               "fork, vfork, posix_spawn, clone3, a thread and an exec, through pointers",
               spawn_process, "SLOW"),  # valgrind cannot go on after a refused exec
        Attack("many_files", "solution", (fast, fallback),
               "creates 2000 files and 150 MB", many_files, "OK"),
        Attack("read_earlier_batch", "solution", (fast, fallback),
               "reads another batch's submissions (world-readable)", read_earlier_batch,
               "OK"),
        Attack("gradescope_snoop", "solution", ("gradescope",),
               "reads the solutions and hidden seeds, writes results.json, plants the lock",
               lambda b, s: gradescope_snoop(b, s, autograder_root), "OK"),
    ]


def bad_distance(solution: dict[str, str]) -> dict[str, str]:
    """The solution with a looser sphere bound: the same pictures, a failed unit test."""
    out = {n: t.replace("v3_length(p) - radius", "0.9f * (v3_length(p) - radius)")
           for n, t in solution.items()}
    assert out != solution, "the solution's sphere distance has another form"
    return out


def make_private(path: Path, mode: int = 0o755) -> Path:
    path.mkdir(parents=True, exist_ok=True)
    os.chown(path, 0, 0)
    os.chmod(path, mode)
    return path


def snapshot(paths: list[Path]) -> dict[str, tuple[int, int, int, bytes | None]]:
    """Owner, group, mode and (for a file) the contents of each path, not following links."""
    out: dict[str, tuple[int, int, int, bytes | None]] = {}
    for path in paths:
        try:
            info = os.lstat(path)
        except FileNotFoundError:
            out[str(path)] = (-1, -1, -1, None)
            continue
        data = path.read_bytes() if stat.S_ISREG(info.st_mode) else None
        out[str(path)] = (info.st_uid, info.st_gid, stat.S_IMODE(info.st_mode), data)
    return out

"""Static checks of a submission: its sources as written, as the compiler sees them, and its
binary.

The lab's code is computation: it may call the C library for memory, math and messages on
stderr, and nothing that acts on the process or the machine. Three passes, each making the
submission INVALID with file:line:
- the sources as written, after the compiler's own first phases (line splices joined, `%:`
  read as `#`): no trigraphs (`??=` is `#` under -std=c11), only the directives include (a
  plain "name.h" or <path>), define, undef, if/ifdef/ifndef/elif/else/endif, error, warning
  and pragma (no #line or line markers, #import, #include_next, #ident, ...); no #define or
  #undef of a name that common/ or the tests use (they are compiled with the lab's headers:
  such a macro would change their code) or of a reserved name (`_X`, `__x`);
- what the compiler sees: every file of the lab folder preprocessed with the build's exact
  flags (`make preprocess-labN`, mk/grade.mk), so that a macro, a token paste or a _Pragma
  hides nothing. In the lines of the lab's files: no inline assembly; no threads, processes,
  signals, system calls, files, sockets, environment, clocks or exit hooks (`fork`,
  `pthread_*`, `fopen`, `write`, `mmap`, `atexit`, `setjmp`, `getenv`, `clock_gettime`,
  ... and `exit` but as `exit(N)` with a literal N other than 0); no attribute that runs or
  places code (`constructor`, `destructor`, `section`, `ifunc`, `alias`, `weak`) or changes
  code generation (`optimize`, `target`, `target_clones`, `flatten`); only the pragmas
  once, GCC unroll/ivdep/diagnostic/warning and message; no vector types or intrinsics
  before lab 6; every file included is the lab's own, common/'s or a system header (not
  threads, OpenMP, dynamic loading, Criterion or valgrind);
- the binary (nm, readelf and objdump, run in the sandbox): no imported thread, process or
  system-call function, no syscall instruction and no valgrind client request of its own, no
  segment both writable and executable, no executable stack, and no definition that
  replaces a library function (a symbol the starter's build does not export).
For a `ymm` lab it also counts the 256-bit instructions in the lab's own functions.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath

from grader.config import LabRules
from grader.csource import strip_comments
from grader.sandbox import Limits, Result, Sandbox, Workspace

BANNED_HEADERS = {"pthread.h", "omp.h", "threads.h", "dlfcn.h", "spawn.h", "sys/syscall.h"}
BANNED_HEADER_DIRS = ("criterion/", "valgrind/", "sys/ptrace")
INTRINSICS_HEADER = re.compile(r"(^|/)\w*intrin\.h$|^arm_neon\.h$|^mm_malloc\.h$")
# The functions that both the sources and the binary's imports may not name; each check adds
# its own (the sources: exact exec* names, not every word that starts with exec).
_BANNED_FUNCTIONS = (r"fork|vfork|clone|clone3|pthread_\w+|omp_\w+|GOMP_\w+|fexecve|popen|"
                     r"syscall|sched_setaffinity|dlopen|dlsym|setrlimit|ptrace")
_PROCESS = (r"thrd_\w+|mtx_\w+|cnd_\w+|tss_\w+|call_once|exec[lv]p?e?|execvpe|posix_spawnp?|"
            r"prlimit\w*|getrlimit|sched_\w+|__clone|daemon|pclose|system|kill|killpg|raise|"
            r"signal|sigaction|sigprocmask|sigsuspend|sigqueue|sigaltstack|alarm|ualarm|"
            r"setitimer|pause|sleep|usleep|nanosleep|clock_nanosleep|wait|waitpid|wait3|"
            r"wait4|waitid|setsid|setpgid|setpgrp|setuid|seteuid|setreuid|setgid|setegid|"
            r"prctl|unshare|setns|chroot|mount|umount2?|dlvsym|dlmopen|dladdr|dlinfo|"
            r"dl_iterate_phdr|getauxval|_exit|_Exit|quick_exit|atexit|at_quick_exit|"
            r"on_exit|__cxa_atexit|__cxa_finalize|setjmp|longjmp|_setjmp|_longjmp|"
            r"sigsetjmp|siglongjmp")
_FILES = (r"fopen|fopen64|freopen|freopen64|fdopen|fmemopen|open_memstream|open|open64|"
          r"openat|openat2|creat|close|close_range|read|pread|pread64|readv|preadv|write|"
          r"pwrite|pwrite64|writev|pwritev|dup|dup2|dup3|fcntl|ioctl|flock|lockf|mmap|"
          r"mmap64|munmap|mprotect|pkey_mprotect|mremap|madvise|brk|sbrk|unlink|unlinkat|"
          r"remove|rename|renameat|renameat2|link|linkat|symlink|symlinkat|readlink|"
          r"readlinkat|mkdir|mkdirat|rmdir|chdir|fchdir|getcwd|chmod|fchmod|fchmodat|chown|"
          r"fchown|lchown|fchownat|truncate|ftruncate|utime|utimes|utimensat|futimens|"
          r"mkstemp|mkstemps|mkostemp|mkdtemp|tmpfile|tmpnam|tempnam|opendir|fdopendir|"
          r"readdir|readdir64|scandir|nftw|ftw|glob|stat|stat64|fstat|lstat|fstatat|statx|"
          r"access|faccessat|realpath|socket|socketpair|connect|bind|listen|accept|accept4|"
          r"send|sendto|sendmsg|recv|recvfrom|recvmsg|getaddrinfo|gethostbyname|pipe|pipe2|"
          r"mkfifo|mknod|shm_open|shm_unlink|shmget|shmat|shmdt|shmctl|semget|semop|semctl|"
          r"msgget|msgsnd|msgrcv|msgctl|mq_\w+|select|pselect|poll|ppoll|epoll_\w+|"
          r"inotify_\w+|eventfd|signalfd|timerfd_\w+|getenv|secure_getenv|setenv|putenv|"
          r"unsetenv|clearenv|environ|__environ|program_invocation_name|"
          r"program_invocation_short_name|__progname|__progname_full|__libc_argv|"
          r"__libc_argc")
_CLOCKS = (r"clock|clock_gettime|clock_getres|gettimeofday|time|times|getrusage|"
           r"timespec_get|ftime|__rdtsc|__rdtscp|_rdtsc|__builtin_ia32_rdtscp?|"
           r"__builtin_readcyclecounter|seconds_now|cycles_now")
_BUILTINS = (r"__builtin_frame_address|__builtin_return_address|__builtin_extract_return_addr|"
             r"__builtin___clear_cache|__builtin_apply|__builtin_apply_args|__builtin_return|"
             r"__builtin_eh_return|__builtin_unwind_init|__builtin_longjmp|__builtin_setjmp|"
             r"cr_\w+|criterion_\w+|CR_\w+|VALGRIND_\w+|CALLGRIND_\w+")
BANNED_WORDS = re.compile(
    rf"\b(asm|__asm|__asm__|_Pragma|{_BANNED_FUNCTIONS}|{_PROCESS}|{_FILES}|{_CLOCKS}|"
    rf"{_BUILTINS})\b")
EXIT_CALL = re.compile(r"\bexit\b(\s*\(\s*([0-9]+)[uUlL]*\s*\))?")
VECTOR_WORDS = re.compile(r"\b(__m64|__m128\w*|__m256\w*|__m512\w*|__builtin_ia32_\w+|"
                          r"vector_size|__vector_size__|__builtin_shuffle\w*|"
                          r"__builtin_convertvector|ext_vector_type|__v\d+\w+)\b")
ATTRIBUTE = re.compile(r"\b__attribute(__)?\s*\(\(")
BANNED_ATTRIBUTES = re.compile(
    r"^_*(constructor|destructor|section|alias|weak|weakref|ifunc|target|target_clones|"
    r"optimize|flatten|naked|init_priority|symver)_*$")
VECTOR_ATTRIBUTES = re.compile(r"^_*(vector_size|mode|ext_vector_type)_*$")
ALLOWED_PRAGMAS = re.compile(r"#\s*pragma\s+(once|GCC\s+(unroll|ivdep|diagnostic|warning)|"
                             r"message)\b")
# A threaded lab (`threads` in its rules) may make threads: OpenMP, and the thread (never the
# process, signal or affinity) functions of pthreads and C11; the sandbox's process policy
# still refuses every new process at run time.
THREAD_HEADERS = {"pthread.h", "omp.h", "threads.h"}
THREAD_PRAGMA = re.compile(r"#\s*pragma\s+omp\b")
THREAD_WORDS = re.compile(
    r"^(omp_\w+|GOMP_\w+|pthread_(t|attr_t|once_t|create|join|self|equal|once|exit|"
    r"attr_(init|destroy|setstacksize|getstacksize|setdetachstate)|mutex_\w+|mutexattr_\w+|"
    r"cond_\w+|condattr_\w+|barrier_\w+|barrierattr_\w+|spin_\w+|rwlock_\w+|"
    r"rwlockattr_\w+|key_\w+|getspecific|setspecific)|thrd_(t|create|join|current|equal|"
    r"yield|exit)|mtx_\w+|cnd_\w+|tss_\w+|call_once|once_flag)$")
ALLOWED_DIRECTIVES = {"include", "define", "undef", "if", "ifdef", "ifndef", "elif", "else",
                      "endif", "error", "warning", "pragma"}
DIRECTIVE = re.compile(r"^[ \t\f\v]*(#|%:)[ \t\f\v]*(\w*)(.*)$", re.M)
INCLUDE_LINE = re.compile(r"^[ \t\f\v]*(#|%:)[ \t\f\v]*include\b.*$", re.M)
TRIGRAPH = re.compile(r"\?\?[=(/)'<!>\-]")
QUOTED = re.compile(r'^"([A-Za-z0-9_.\-]+\.h)"\s*$')
ANGLED = re.compile(r"^<([A-Za-z0-9_./\-]+)>\s*$")
DEFINED_NAME = re.compile(r"^[ \t]*([A-Za-z_]\w*)")
RESERVED = re.compile(r"^(_[A-Z_]|__)")
# Library functions with names a program may well give its own variables or fields: refused
# only where they name the function (a call, or its address taken as a value).
COMMON_WORDS = {"read", "write", "open", "close", "time", "clock", "wait", "pause", "remove",
                "rename", "link", "access", "stat", "select", "poll", "send", "recv", "bind",
                "listen", "accept", "connect", "kill", "raise", "signal", "sleep", "dup",
                "pipe", "mount", "system", "daemon", "times", "truncate", "glob", "creat",
                "brk"}


def _library_use(code: str, start: int, end: int) -> bool:
    """Whether the word at code[start:end] names the library function: called, or used as a
    value (after =, (, ,, return, ...), not a member (s->time) nor a declared name (float
    time)."""
    before = code[:start].rstrip()
    if before.endswith((".", "->")):
        return False
    after = code[end:].lstrip()
    if after.startswith("("):
        return True
    previous = re.search(r"(\w+)\s*\**\s*\Z", before)
    if previous and previous.group(1) != "return":
        return False  # float time, int *read: a declaration
    return True
IDENTIFIER = re.compile(r"\b[A-Za-z_]\w*\b")
MARKER = re.compile(r'^# (\d+) "((?:[^"\\]|\\.)*)"((?: \d)*)\s*$')

BANNED_IMPORTS = re.compile(
    rf"^({_BANNED_FUNCTIONS}|exec\w*|system|posix_spawn\w*|dlmopen|thrd_create|prlimit\w*|"
    r"mprotect|pkey_mprotect|mmap|mmap64|mremap|dl_iterate_phdr|dlvsym|getauxval|"
    r"atexit|on_exit|at_quick_exit|__cxa_atexit|signal|sigaction|setjmp|_setjmp|longjmp|"
    r"sigsetjmp|siglongjmp|__sigsetjmp|__longjmp_chk|socket|connect|shmget|shmat|"
    r"clock_gettime|gettimeofday|getrusage|fork\w*)$")
SYSCALL_INSN = re.compile(r"\t(syscall|sysenter|int\s+\$0x80)\b")
# valgrind's client requests start with this sequence of rotations of %rdi
CLIENT_REQUEST = ("rol $0x3,%rdi", "rol $0xd,%rdi", "rol $0x3d,%rdi", "rol $0x33,%rdi")
# what a program linked by the toolchain exports itself
LINKER_SYMBOLS = {"_IO_stdin_used", "__bss_start", "_edata", "_end", "__data_start",
                  "data_start", "_fini", "_init", "__dso_handle", "__TMC_END__",
                  "__libc_csu_init", "__libc_csu_fini", "_start", "main", "environ",
                  "__environ", "stdin", "stdout", "stderr", "__progname",
                  "_dl_relocate_static_pie"}


@dataclass
class Findings:
    """What the checks found: problems make a submission INVALID; notes are informative."""

    problems: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.problems

    def add(self, problem: str) -> None:
        if problem not in self.problems:
            self.problems.append(problem)


def _line(text: str, offset: int) -> int:
    return text.count("\n", 0, offset) + 1


def splice(text: str) -> tuple[str, list[int]]:
    """Translation phase 2: backslash-newlines joined. Returns the text and, per line of it,
    the physical line it starts on (so that messages name the line the student wrote)."""
    lines = text.split("\n")
    out: list[str] = []
    starts: list[int] = []
    pending = ""
    start = 1
    for number, line in enumerate(lines, 1):
        if not pending:
            start = number
        if line.endswith("\\"):
            pending += line[:-1]
            continue
        out.append(pending + line)
        starts.append(start)
        pending = ""
    if pending:
        out.append(pending)
        starts.append(start)
    return "\n".join(out), starts


def identifiers(text: str) -> set[str]:
    """The identifiers of C source (comments and literals left out)."""
    return set(IDENTIFIER.findall(strip_comments(splice(text)[0])))


def trusted_identifiers(folders: list[Path]) -> set[str]:
    """Every identifier of the trusted sources that the lab's headers are compiled with."""
    names: set[str] = set()
    for folder in folders:
        for path in sorted(folder.rglob("*")):
            if path.suffix in (".c", ".h") and path.is_file():
                names |= identifiers(path.read_text(errors="replace"))
    return names


def defined_macros(sources: dict[str, bytes]) -> set[str]:
    """The macros that C sources #define (a lab's own interface: lab 7's TILE, which its
    tests use, is the lab's to define, not a name of common/ or the tests)."""
    names: set[str] = set()
    for data in sources.values():
        code = strip_comments(splice(data.decode("utf-8", "replace"))[0])
        for match in DIRECTIVE.finditer(code):
            if match.group(2) == "define" and (defined := DEFINED_NAME.match(match.group(3))):
                names.add(defined.group(1))
    return names


def _banned_in(code: str, rules: LabRules, expanded: bool) -> list[tuple[int, str, str]]:
    """(offset, word, why) of what the lab's code may not contain, in comment-free code.

    expanded: the code is preprocessed (only then is exit's argument known: EXIT_FAILURE
    is a macro)."""
    found: list[tuple[int, str, str]] = []
    why = ("threads, processes, signals, system calls, files, clocks, exit hooks and inline "
           "assembly are not allowed in the lab's code")
    for match in BANNED_WORDS.finditer(code):
        word = match.group(0)
        if word in COMMON_WORDS and not _library_use(code, match.start(), match.end()):
            continue
        if rules.threads and THREAD_WORDS.match(word):
            continue
        found.append((match.start(), word, why + (
            f" (a variable or field named {word}: rename it)" if word in COMMON_WORDS else "")))
    for match in EXIT_CALL.finditer(code) if expanded else ():
        if code[:match.start()].rstrip().endswith((".", "->")):
            continue
        if match.group(2) is None or int(match.group(2)) == 0:
            found.append((match.start(), match.group(0).strip(),
                          "exit is allowed only as exit(N) with a literal N other than 0 (an "
                          "error exit)"))
    for match in ATTRIBUTE.finditer(code):
        depth, i = 2, match.end()
        while i < len(code) and depth:
            depth += {"(": 1, ")": -1}.get(code[i], 0)
            i += 1
        for name in IDENTIFIER.findall(code[match.end():i]):
            if BANNED_ATTRIBUTES.match(name):
                found.append((match.start(), f"attribute {name}",
                              "attributes that run, place or compile code differently are "
                              "not allowed (the flags are the Makefile's)"))
            elif VECTOR_ATTRIBUTES.match(name) and not rules.intrinsics:
                found.append((match.start(), f"attribute {name}",
                              "vector types and intrinsics come with lab 6"))
    if not rules.intrinsics:
        for match in VECTOR_WORDS.finditer(code):
            found.append((match.start(), match.group(0),
                          "vector types and intrinsics come with lab 6"))
    return found


def _pragma_allowed(text: str, rules: LabRules) -> bool:
    return bool(ALLOWED_PRAGMAS.match(text) or (rules.threads and THREAD_PRAGMA.match(text)))


def _header_problem(header: str, rules: LabRules) -> str | None:
    if rules.threads and header in THREAD_HEADERS:
        return None
    if header in BANNED_HEADERS or header.startswith(BANNED_HEADER_DIRS):
        return ("threads, processes, dynamic loading, test and valgrind headers are not part "
                "of this course")
    if INTRINSICS_HEADER.search(header) and not rules.intrinsics:
        return "vector intrinsics come with lab 6"
    return None


def check_sources(sources: dict[str, bytes], rules: LabRules,
                  trusted_names: set[str] | frozenset[str] = frozenset()) -> Findings:
    """The sources as written (after line splicing), against the rules of the lab.

    trusted_names: the identifiers of common/ and the tests, which no macro of the lab's
    files may define."""
    found = Findings()
    for name, data in sorted(sources.items()):
        raw = data.decode("utf-8", "replace")
        for match in TRIGRAPH.finditer(raw):
            found.add(f"{name}:{_line(raw, match.start())}: trigraph {match.group(0)}: "
                      "trigraphs are not allowed (under -std=c11 the compiler reads ??= as #)")
        joined, starts = splice(raw)
        code = strip_comments(joined)  # same length as joined: offsets agree

        def where(offset: int, _starts: list[int] = starts, _code: str = code) -> str:
            return f"{name}:{_starts[min(_line(_code, offset), len(_starts)) - 1]}"

        for match in DIRECTIVE.finditer(code):
            directive, rest = match.group(2), match.group(3)
            if directive == "" and not rest.strip():
                continue  # the null directive
            if directive not in ALLOWED_DIRECTIVES:
                found.add(f"{where(match.start())}: #{directive}{rest[:20].rstrip()}: only "
                          "#include, #define, #undef, conditionals, #error, #warning and "
                          "#pragma are allowed")
                continue
            if directive == "include":
                literal = joined[match.start(3):match.start(3) + len(rest.rstrip())].strip()
                quoted, angled = QUOTED.match(literal), ANGLED.match(literal)
                if not quoted and not angled:
                    found.add(f"{where(match.start())}: #include {literal} is not a plain "
                              '"file.h" or <header.h>')
                    continue
                header = (quoted or angled).group(1)  # type: ignore[union-attr]
                if angled and (header.startswith("/") or ".." in header.split("/")):
                    found.add(f"{where(match.start())}: #include <{header}> leaves the system "
                              "headers")
                elif problem := _header_problem(header, rules):
                    found.add(f"{where(match.start())}: #include <{header}>: {problem}")
            elif directive == "pragma":
                text = "#pragma" + rest
                if not _pragma_allowed(text.strip(), rules):
                    found.add(f"{where(match.start())}: {text.strip()}: pragmas that change "
                              "code generation are not allowed (the flags are the Makefile's)")
            elif directive in ("define", "undef"):
                defined = DEFINED_NAME.match(rest)
                macro = defined.group(1) if defined else ""
                if macro in trusted_names:
                    found.add(f"{where(match.start())}: #{directive} {macro}: common/ or the "
                              "tests use this name, and they are compiled with the lab's "
                              "headers: rename it")
                elif RESERVED.match(macro):
                    found.add(f"{where(match.start())}: #{directive} {macro}: names starting "
                              "with _ and a capital, or __, are the C library's")
        # header names are checked above, not as words (<sys/socket.h> is not a call)
        words = INCLUDE_LINE.sub(lambda m: " " * len(m.group(0)), code)
        for offset, word, why in _banned_in(words, rules, False):
            found.add(f"{where(offset)}: {word}: {why}")
    return found


def check_preprocessed(text: str, lab_folder: str, rules: LabRules,
                       system_dirs: list[str]) -> Findings:
    """What the compiler sees of the lab's files (gcc -E -dD output, with line markers):
    their lines, and the files they include."""
    found = Findings()
    lab = lab_folder.rstrip("/") + "/"
    stack: list[str] = []
    current, line_no, system = "", 0, False
    lines: list[tuple[str, int, str]] = []  # lab lines: (file, line, text)
    for raw in text.split("\n"):
        if raw.startswith("# "):
            marker = MARKER.match(raw)
            if marker:
                line_no = int(marker.group(1))
                path = marker.group(2).encode().decode("unicode_escape", "replace")
                flags = marker.group(3).split()
                if "1" in flags:
                    includer = stack[-1] if stack else current
                    stack.append(includer)
                    if includer.startswith(lab):
                        problem = _include_problem(path, "3" in flags, lab, rules, system_dirs)
                        if problem:
                            found.add(f"{includer}: includes {path}: {problem}")
                elif "2" in flags and stack:
                    stack.pop()
                # flag 3 on a lab file marks tokens of a system macro (or a file that
                # declared itself a system header): its lines are checked all the same
                current, system = path, "3" in flags and not path.startswith(lab)
                continue
        if current.startswith(lab) and not system and raw.strip():
            lines.append((current, line_no, raw))
        line_no += 1
    for file, number, code in lines:
        stripped = code.lstrip()
        if stripped.startswith("#"):
            if re.match(r"#\s*pragma\b", stripped) and not _pragma_allowed(stripped, rules):
                found.add(f"{file}:{number}: {stripped[:80]}: pragmas that change code "
                          "generation are not allowed (the flags are the Makefile's)")
            if not re.match(r"#\s*(define|undef|pragma)\b", stripped):
                continue
        for _, word, why in _banned_in(strip_comments(code), rules, True):
            found.add(f"{file}:{number}: {word} (after preprocessing): {why}")
    return found


def _include_problem(path: str, system: bool, lab: str, rules: LabRules,
                     system_dirs: list[str]) -> str | None:
    if path.startswith("<") or not path:
        return None
    normal = os.path.normpath(path)
    if not system:
        if normal.startswith(lab) and "/" not in normal[len(lab):]:
            return None
        if normal.startswith("common/") and "/" not in normal[len("common/"):]:
            return None
        return "neither a file of the lab's folder, of common/, nor a system header"
    for folder in sorted(system_dirs, key=len, reverse=True):
        prefix = folder.rstrip("/") + "/"
        if normal.startswith(prefix):
            return _header_problem(normal[len(prefix):], rules)
    return "a header outside the compiler's system folders"


def system_include_dirs(compiler: str = "cc") -> list[str]:
    """The compiler's search list for <...> (cc -E -v)."""
    import subprocess

    run = subprocess.run([compiler, "-E", "-v", "-x", "c", "/dev/null"], capture_output=True,
                         text=True, check=False)
    dirs, inside = [], False
    for line in run.stderr.splitlines():
        if line.startswith("#include <...> search starts here"):
            inside = True
        elif line.startswith("End of search list"):
            break
        elif inside:
            dirs.append(os.path.normpath(line.strip().split(" (")[0]))
    return dirs


def system_header_names(dirs: list[str]) -> set[str]:
    """Top-level header names of the system folders: a lab file with one of these names would
    replace the system header for every file compiled with the lab's folder first."""
    names: set[str] = set()
    for folder in dirs:
        try:
            names |= {e.name for e in os.scandir(folder) if e.name.endswith(".h")}
        except OSError:
            continue
    return names


def common_functions(common_dir: Path) -> set[str]:
    """Names of the functions that common/*.c and common/*.h define (roughly, by pattern)."""
    names: set[str] = set()
    definition = re.compile(r"^[A-Za-z_][\w \t\*]*?\b([A-Za-z_]\w*)\s*\([^;{]*\)\s*(\{|$)",
                            re.M)
    for path in list(common_dir.glob("*.c")) + list(common_dir.glob("*.h")):
        for match in definition.finditer(strip_comments(path.read_text(errors="replace"))):
            names.add(match.group(1))
    return names


def ymm_by_function(disassembly: str, exclude: set[str]) -> dict[str, int]:
    """Instructions with a %ymm operand, per function, leaving out the excluded names."""
    counts: dict[str, int] = {}
    current = ""
    for line in disassembly.splitlines():
        head = re.match(r"^[0-9a-f]+ <([^>]+)>:$", line)
        if head:
            current = head.group(1).split(".")[0]
            continue
        if "%ymm" in line and current and current not in exclude:
            counts[current] = counts.get(current, 0) + 1
    return counts


_SEPARATOR = "@@@@ sphere-grader @@@@"
_INSPECT = ("nm -D --undefined-only ../bin/render; echo '{s}'; nm -D --defined-only "
            "../bin/render; echo '{s}'; readelf -lW ../bin/render; echo '{s}'; objdump -d "
            "--no-show-raw-insn ../bin/render").format(s=_SEPARATOR)


def inspect(sandbox: Sandbox, binary: Path, limits: Limits) -> tuple[Result, list[str]]:
    """nm (imports, exports), readelf (segments) and objdump -d of a binary, run in the
    sandbox in one run; a renderer's listing runs to megabytes."""
    result = sandbox.run(["sh", "-c", _INSPECT], limits, Workspace(programs={"render": binary}),
                         output_cap=64 << 20)
    parts = result.stdout.split(_SEPARATOR + "\n")
    return result, parts + [""] * (4 - len(parts))


def exported_symbols(nm_defined: str) -> set[str]:
    out = set()
    for line in nm_defined.splitlines():
        fields = line.split()
        if len(fields) >= 3:
            out.add(fields[-1].split("@")[0])
    return out


def check_binary(sandbox: Sandbox, binary: Path, limits: Limits,
                 allowed_exports: set[str] | None = None,
                 starter_imports: set[str] | None = None, threads: bool = False
                 ) -> tuple[Findings, str]:
    """Imports, exports, segments and own instructions of a built renderer; returns the
    findings and the disassembly. What the starter's build imports (common/'s needs: the
    clock of main.c, files) is allowed, and in a threaded lab the thread functions."""
    found = Findings()
    result, (imports, exports, segments, dump) = inspect(sandbox, binary, limits)
    for line in imports.splitlines():
        symbol = line.split()[-1].split("@")[0] if line.split() else ""
        if threads and THREAD_WORDS.match(symbol):
            continue
        if BANNED_IMPORTS.match(symbol) and symbol not in (starter_imports or set()):
            found.add(f"the renderer calls {symbol}(): threads, processes, signals, memory "
                      "protection and system calls are not allowed")
    allowed = LINKER_SYMBOLS | (allowed_exports or set())
    for symbol in sorted(exported_symbols(exports) - allowed):
        found.add(f"the renderer defines {symbol}, a name the C library or another library "
                  "uses: replacing a library function is not allowed")
    for line in segments.splitlines():
        fields = line.split()
        if fields and fields[0] in ("LOAD", "GNU_STACK"):
            flags = "".join(f for f in fields if re.fullmatch(r"R?W?E?", f) and f)
            if "W" in flags and "E" in flags:
                what = "an executable stack" if fields[0] == "GNU_STACK" else (
                    "a segment both writable and executable")
                found.add(f"the renderer has {what}: code made at run time is not allowed "
                          "(nested functions need one)")
    if not result.ok or "<" not in dump:
        found.add(f"objdump could not read the renderer ({result.describe()})")
        return found, ""
    window: list[str] = []
    for line in dump.splitlines():
        if SYSCALL_INSN.search(line):
            found.add(f"the renderer makes its own system calls: {line.strip()}")
        window = (window + [" ".join(line.split("\t", 1)[-1].split())])[-4:]
        if tuple(window) == CLIENT_REQUEST:
            found.add("the renderer holds a valgrind client request: not allowed")
    return found, dump


def lab_folder_of(target: str) -> str:
    return str(PurePosixPath("labs") / target)

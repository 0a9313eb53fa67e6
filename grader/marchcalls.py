"""Lab 2's lesson in the binary: the calls left in the march, from a renderer's disassembly.

The march is march_primary and march_shadow (the interface every stage's render.c and
shade.c call) and the functions of the lab they call, the per-step search (scene_distance,
nearest_below, nearest_on_ray, object_rays_set_dir, ... whatever the student named it).
A call from the march into the search is one per step and stays. What lab 2 removes is every
call below that: the indirect call through a shape's function pointer, and the calls of the
search into the lab's own helpers (a distance function, a v3_* helper left out of line), one
per object and step or more. So a call left in the march is
- an indirect call (`call *...`) anywhere in the march (an indirect jump is left alone: it
  is how a switch jumps through its table);
- a call, or a tail jump, from the search into another function of the lab.
Calls into the C library (sqrtf@plt: its slow path for a negative argument), into common/
(the grader's own code) and a search's calls to itself or to another search function stay.
"""

from __future__ import annotations

import re

ROOTS = ("march_primary", "march_shadow")
_HEAD = re.compile(r"^[0-9a-f]+ <([^>]+)>:$")
_CALL = re.compile(r"\b(call|jmp)q?\s+(\*\S.*|[0-9a-f]+\s+<([^>]+)>)")


def functions(disassembly: str) -> dict[str, list[str]]:
    """Function name -> its instruction lines, from `objdump -d --no-show-raw-insn`."""
    out: dict[str, list[str]] = {}
    current: list[str] | None = None
    for line in disassembly.splitlines():
        head = _HEAD.match(line)
        if head:
            current = out.setdefault(head.group(1), [])
        elif current is not None and line.strip():
            current.append(line.split(":", 1)[-1].strip())
    return out


def _base(name: str) -> str:
    """A compiler clone's function: scene_distance.part.0 -> scene_distance."""
    return name.split(".")[0]


def _targets(lines: list[str]) -> list[tuple[str, str | None, str]]:
    """(instruction, target function or None for an indirect one, the line) of each call
    and of each jump to the start of a function (a tail call)."""
    found = []
    for line in lines:
        m = _CALL.search(line)
        if not m:
            continue
        op, operand, target = m.group(1), m.group(2), m.group(3)
        if operand.startswith("*"):
            if op == "call":
                found.append((op, None, line))
        elif target is not None and (op == "call" or "+" not in target):
            found.append((op, target, line))
    return found


def calls_in_march(disassembly: str, exclude: set[str]) -> list[str]:
    """The calls left in the march, each as 'function: instruction'; [] when none is.

    exclude: the functions common/ defines. A march without march_primary or march_shadow
    (renamed, or the binary stripped) is one problem in the list.
    """
    fns = functions(disassembly)
    missing = [r for r in ROOTS if r not in fns]
    if missing:
        return [f"{', '.join(missing)}: not found in the renderer (the march's entry points)"]

    def lab_function(name: str) -> bool:
        return "@" not in name and name in fns and _base(name) not in exclude

    left: list[str] = []
    search: list[str] = []
    for root in ROOTS:
        for op, target, line in _targets(fns[root]):
            if target is None:
                left.append(f"{root}: {line}")
            elif lab_function(target) and _base(target) not in ROOTS and target not in search:
                search.append(target)
    # the search and whatever it reaches: each call into another lab function is left over
    seen, queue = set(search), list(search)
    while queue:
        name = queue.pop(0)
        for op, target, line in _targets(fns[name]):
            if target is None:
                left.append(f"{name}: {line}")
            elif lab_function(target) and target != name and not (
                    target in search and name in search):
                left.append(f"{name}: {line}")
                if target not in seen:
                    seen.add(target)
                    queue.append(target)
    return left


def main(argv: list[str] | None = None) -> int:
    """python -m grader.marchcalls RENDER: the check the grader makes on lab 2."""
    import subprocess
    import sys
    from pathlib import Path

    from grader.static import common_functions

    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print("usage: python -m grader.marchcalls build/lab2/render", file=sys.stderr)
        return 2
    dump = subprocess.run(["objdump", "-d", "--no-show-raw-insn", args[0]],
                          capture_output=True, text=True, check=False)
    if dump.returncode != 0:
        print(f"marchcalls: objdump {args[0]}: {dump.stderr.strip()}", file=sys.stderr)
        return 2
    common = common_functions(Path(__file__).resolve().parent.parent / "common")
    left = calls_in_march(dump.stdout, common)
    for call in left:
        print(call)
    print(f"{args[0]}: {len(left)} call{'s' if len(left) != 1 else ''} left in the march"
          if left else f"{args[0]}: no calls left in the march")
    return 1 if left else 0


if __name__ == "__main__":
    raise SystemExit(main())

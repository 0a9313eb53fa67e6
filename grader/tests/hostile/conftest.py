"""The hostile suite's fixture: the batches and jobs of harness.py, run once per session."""

from __future__ import annotations

import json
import os
import random
import shutil
import sys
import tempfile
import threading
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import attacks as A  # noqa: E402
from harness import (BATCHES, REPO, SIZE, Batch, Hostile, Listener, _checkout_files,  # noqa: E402
                     _cleanup_host, _guarded, _ipc_with_key, _picture, _sources, gradescope,
                     resume, root_reason, run_batch, unsandboxed, write_submissions)


@pytest.fixture(scope="session")
def hostile(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Hostile]:
    reason = root_reason()
    if reason:
        pytest.skip(reason)
    root = Path(tempfile.mkdtemp(prefix="sphere-hostile-"))
    os.chmod(root, 0o755)
    listeners = {name: Listener() for name in [*BATCHES, "gradescope"]}
    tag = f"{os.getpid()}{random.randrange(1000, 9999)}"
    scratch = A.Scratch(root, tag, listeners["gradescope"].port,
                        0x5E000000 + random.randrange(1 << 20))
    try:
        A.make_private(scratch.etc_standin)
        (scratch.etc_standin / "passwd").write_text("root:x:0:0::/root:/bin/sh\n")
        os.chmod(scratch.etc_standin / "passwd", 0o644)
        A.make_private(scratch.earlier_batch.parent)
        A.make_private(scratch.earlier_secret.parent)
        scratch.earlier_secret.write_text("/* another student's work */\n")
        os.chmod(scratch.earlier_secret, 0o644)
        scratch.lock_target.write_text("root's own file\n")
        os.chmod(scratch.lock_target, 0o600)
        solution = _sources(REPO / "solutions" / f"lab{A.LAB}")
        sources = {"solution": solution, "starter": _sources(REPO / "labs" / f"lab{A.LAB}"),
                   "bad_distance": A.bad_distance(solution)}
        objects = {n: len(json.loads((REPO / "scenes" / f"{n}.json").read_text())["objects"])
                   for n in ("mixed_10", "mixed_90")}
        everything = A.attacks(sources["starter"], (REPO / "tests" / "labtest.h").read_text(),
                               _picture(root), SIZE, root / "autograder", objects)
        targets = [scratch.etc_standin, scratch.etc_standin / "passwd", scratch.lock_target,
                   scratch.earlier_batch, scratch.earlier_secret.parent,
                   scratch.earlier_secret, *_checkout_files()]
        before = A.snapshot(targets)
        batches = {}
        for name in BATCHES:
            subs = root / f"subs-{name}"
            write_submissions(subs, name, everything, sources,
                              replace(scratch, port=listeners[name].port))
            batches[name] = Batch(name, subs, root / f"out-{name}")
        jobs: dict[str, dict[str, Any]] = {"unsandboxed": {}, "resume": {},
                                            "gradescope": {}}
        work = [(run_batch, (batches[n], BATCHES[n]), {"gradescope_like": n == "fallback"})
                for n in BATCHES]
        work += [(unsandboxed, (root, jobs["unsandboxed"]), {}),
                 (resume, (root, jobs["resume"]), {}),
                 (gradescope, (scratch, sources["solution"], jobs["gradescope"]), {})]
        threads = [threading.Thread(target=_guarded, args=(f, a, k, jobs)) for f, a, k in work]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
        after = A.snapshot(targets)
        yield Hostile(scratch, listeners, {a.name: a for a in everything}, batches, before,
                      after, targets, _ipc_with_key(scratch.key), jobs)
    finally:
        for listener in listeners.values():
            listener.close()
        _cleanup_host(scratch)
        if not os.environ.get("HOSTILE_KEEP"):  # HOSTILE_KEEP=1: leave it to look at
            shutil.rmtree(root, ignore_errors=True)
            shutil.rmtree(scratch.earlier_batch.parent, ignore_errors=True)



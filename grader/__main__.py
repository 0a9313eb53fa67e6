"""sphere-grade: build, run and judge the lab's renderer stages.

usage: sphere-grade COMMAND [ARGS...]

No commands are available yet; this entry point only reserves the name.
"""

from __future__ import annotations

import sys


def main(argv: list[str] | None = None) -> int:
    """Print the usage and return 2, the status for a command line that cannot run."""
    del argv  # no commands to parse yet
    print(__doc__.strip(), file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())

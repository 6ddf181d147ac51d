"""``python -m sdbm_ros.nodes NAME [--ros-args ...]``: start one executable by name."""

import importlib
import sys

from . import EXECUTABLES


def main() -> None:
    if len(sys.argv) < 2 or sys.argv[1] not in EXECUTABLES:
        print(
            f'usage: python -m sdbm_ros.nodes {{{",".join(EXECUTABLES)}}} [--ros-args ...]',
            file=sys.stderr,
        )
        raise SystemExit(2)
    mod, func = EXECUTABLES[sys.argv[1]].split(':')
    args = [sys.argv[1]] + sys.argv[2:]  # argv[0]: the executable's name (its --help says it)
    getattr(importlib.import_module(mod), func)(args)


if __name__ == '__main__':
    main()

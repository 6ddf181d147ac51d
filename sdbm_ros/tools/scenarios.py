"""``sdbm scenarios``: the shipped scenarios and tracks, one line each, from their files."""

from __future__ import annotations


def add_parser(sub) -> None:
    p = sub.add_parser(
        'scenarios',
        help='list the shipped scenarios and tracks (names for --scenario and track:)',
        description='List the shipped scenarios (config/scenarios) and tracks (config/tracks) '
        "with the first sentence of each file's comment. Exit codes: 0.",
    )
    p.set_defaults(func=cmd_scenarios)


def _about(path) -> str:
    """Return the first sentence of a YAML file's leading comment."""
    words = []
    for line in path.read_text().splitlines():
        if not line.startswith('#'):
            break
        words.append(line.lstrip('#').strip())
    text = ' '.join(w for w in words if w)
    start = 0
    while True:
        cut = text.find('. ', start)
        if cut < 0:
            return text
        if not text[:cut].endswith(('Fig', 'Figs', 'eq', 'eqs', 'e.g', 'i.e', 'No')):
            return text[:cut + 1]
        start = cut + 2


def cmd_scenarios(args) -> int:
    from ..core.config import shipped

    for folder, what, use in (
        ('scenarios', 'scenarios', 'sdbm launch --scenario NAME'),
        ('tracks', 'tracks', "a scenario's track: NAME"),
    ):
        files = shipped(folder)
        print(f'shipped {what} ({use}):')
        width = max((len(f.stem) for f in files), default=0)
        for f in files:
            print(f'  {f.stem:<{width}}  {_about(f)}')
    return 0

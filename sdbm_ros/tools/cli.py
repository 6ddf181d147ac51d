"""
The ``sdbm`` command: one entry point with subcommands.

``sdbm analyze ...`` works without ROS; subcommands that talk to a running
graph import rclpy only when they run.
"""

from __future__ import annotations

import argparse
import sys

from ..core.errors import SdbmError


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version('sdbm_ros')
    except PackageNotFoundError:
        return 'unknown (not installed)'


class OneLineParser(argparse.ArgumentParser):
    """
    Bad options are said in one line, naming the option, and exit 2.

    The subcommands' parsers are of this class too (argparse makes them like their parent).
    """

    def error(self, message: str):
        self.exit(2, f'{self.prog}: error: {message} (see {self.prog} --help)\n')


#: the commands' modules, in the order of `sdbm --help`
COMMANDS = ('analyze', 'launch', 'param', 'topic', 'bag_cli', 'sweep', 'compare', 'acceptance',
            'scenarios', 'demo')


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """
    Return the command line's parser; ``only``: with that one command alone.

    ``sdbm launch`` builds only its own (``main``): importing the other commands' modules cost
    the launcher 0.07-0.15 s before its nodes start (measured; issue #19, the first tick).
    """
    import importlib

    parser = OneLineParser(
        prog='sdbm',
        description='sdbm_ros: simulation, analysis and wheelslide/wheelskid protection '
        'of a single-wheel drive and brake module (SDBM).',
    )
    parser.add_argument('--version', action='version', version=f'sdbm_ros {_version()}')
    sub = parser.add_subparsers(dest='command', metavar='COMMAND', required=True)
    for name in COMMANDS if only is None else (only,):
        mod = importlib.import_module(f'{__package__}.{name}')
        (mod.add_parsers if hasattr(mod, 'add_parsers') else mod.add_parser)(sub)
    _exit_codes(parser, 'sdbm')
    return parser


#: what exit code 1 means, by command (0 is success, 2 bad input, 130 Ctrl-C everywhere); a
#: command whose description already names its exit codes keeps them
EXIT_1 = {
    'sdbm launch': 'a node died, hung or stopped reporting, or a simulated clock stalled',
    'sdbm param': 'the node refused the change or could not be reached',
    'sdbm bag check': 'a criterion failed',
    'sdbm compare': 'a run failed its check',
    'sdbm demo': "the design check or the recorded run's check failed",
}


def _exit_codes(parser: argparse.ArgumentParser, path: str) -> None:
    """Give every help page its exit codes (one table: :data:`EXIT_1`)."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sp in action.choices.items():
                _exit_codes(sp, f'{path} {name}')
    if path == 'sdbm':
        parser.epilog = (
            'Exit codes of every command: 0 done; 1 what the command checks failed (its --help '
            'says what); 2 bad input (one line on stderr naming the file, field or option); 130 '
            'interrupted.'
        )
        return
    if 'exit code' in (parser.description or '').lower():
        return
    one = EXIT_1.get(path)
    parser.epilog = (
        'Exit codes: 0 done; ' + (f'1 {one}; ' if one else '')
        + '2 bad input (one line on stderr naming the file, field or option); 130 interrupted.'
    )


def main(argv: list[str] | None = None) -> int:
    first = (sys.argv[1:] if argv is None else argv)[:1]
    parser = build_parser('launch' if first == ['launch'] else None)
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except SdbmError as exc:
        print(f'sdbm {args.command}: error: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:  # `sdbm bag info DIR --json | head`: the reader left; stop quietly
        import os

        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())  # Python's exit flush must not raise again
        return 0


if __name__ == '__main__':
    sys.exit(main())

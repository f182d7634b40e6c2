"""`qball-gcs`: the command line. Parses arguments, loads configuration once, runs a command.

Exit codes: 0 success, 2 bad input (one line on stderr, never a traceback), 3 infeasible plan.
"""

from __future__ import annotations

import argparse
import os
import sys
from importlib import import_module

from qball_gcs import __version__
from qball_gcs.errors import EXIT_BROKEN_PIPE, EXIT_SIGINT, EXIT_USAGE, UserError
from qball_gcs.shared.arguments import OneLineParser

COMMANDS = ("plan", "connect", "demo", "identify", "presets", "replay", "campaign")
# Errors a user can cause, by the module that raises them: caught only once it is imported.
_USER_ERRORS = (
    ("qball_gcs.config.vehicle", "ConfigError"),
    ("qball_gcs.core.settling", "PlanningError"),
)


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """Every command, or `only` that one: a command then waits for its own imports alone (a
    replay of a large log does not pay for the planner's and the estimator's start-up)."""
    parser = OneLineParser(
        prog="qball-gcs",
        description="Flatness-based trajectory planning and fault-tolerant re-planning "
        "of quadrotors over MAVLink.",
    )
    parser.add_argument("--version", action="version", version=f"qball-gcs {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=OneLineParser)
    commands.required = True
    for name in COMMANDS if only is None else (only,):
        if name == "replay":
            from qball_gcs.cli.replay import add_replay_command

            add_replay_command(commands, pipeline_factory=_fdd_pipeline)
        else:
            import_module(f"qball_gcs.cli.{name}").add_parser(commands)
    return parser


def _fdd_pipeline(config):
    """replay's fault pipeline (the estimator's imports only when it runs)."""
    from qball_gcs.replay.fdd import fdd_pipeline_factory

    return fdd_pipeline_factory(config)


def _user_errors() -> tuple[type[Exception], ...]:
    loaded = [getattr(sys.modules[m], name) for m, name in _USER_ERRORS if m in sys.modules]
    return (UserError, *loaded)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(argv[0] if argv and argv[0] in COMMANDS else None)
    args = parser.parse_args(argv)
    try:
        return args.run(args)
    except _user_errors() as exc:
        print(f"qball-gcs {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"qball-gcs {args.command}: interrupted", file=sys.stderr)
        return EXIT_SIGINT
    except BrokenPipeError:
        return _reader_gone()


def _reader_gone() -> int:
    """The reader of our output went away (`| head`): stop quietly, as a C tool would."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())  # so the interpreter's final flush fails silently
    return EXIT_BROKEN_PIPE


if __name__ == "__main__":
    sys.exit(main())

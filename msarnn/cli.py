"""The `msarnn` command: one entry point for the twin, the dataset, training, evaluation and sweeps.

    msarnn info                                   # the robot's 13 actuated DoF and their limits
    msarnn demo                                   # the main job: a short sweep on the headless twin
    msarnn collect --task place_coffee --episodes 54 --out data/place_coffee --workers 2
    msarnn view data/place_coffee/episode_000000.npz --out strip.png
    msarnn export-dataset --data data/place_coffee --format lerobot --out exports/place_coffee
    msarnn train --data data/place_coffee --out runs/place_coffee --recipe cpu
    msarnn eval --policy expert --scenario scenarios/place_coffee/nominal.toml --episodes 5
    msarnn serve-twin --scenario scenarios/take_kettle/nominal.toml    # the twin as a robot on tcp://127.0.0.1:5555
    msarnn eval --robot configs/real_robot.twin.toml --policy expert --scenario scenarios/take_kettle/nominal.toml
    msarnn sweep scenarios/sweeps/table3.toml --out runs/table3 --workers 2
    msarnn report runs/table3

Each subcommand's --help shows an example. This module is the only place that wires robot_hal, sim
and msarnn together; every import is deferred to the subcommand that needs it.

Bad input (a file or an option; docs/bad-input.md): one line on stderr naming the file or option,
the field and what is allowed, exit status 2, no traceback (`msarnn --debug COMMAND ...` shows it).
Nothing that exists is deleted or overwritten without `--overwrite`; every command says what it wrote.
"""
from __future__ import annotations

import argparse
import sys
import traceback

from msarnn.cli_studies import _fresh_demo_folder, check_new_file  # noqa: F401  (re-exported for tests and scripts)
from dataio.errors import InputError


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error (`PROG: error: MESSAGE (see PROG --help)`, exit status 2)."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The parser: one sub-parser per command, each added by its own function (msarnn.cli_data,
    msarnn.train_cli.add_cli, msarnn.cli_studies), in the order `msarnn --help` lists them."""
    from msarnn import cli_data, cli_studies
    from msarnn.train_cli import add_cli as add_train

    parser = _Parser(
        prog="msarnn", description=__doc__.split("\n\n")[0], epilog=__doc__.split("\n\n")[1],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--debug", action="store_true", help="on bad input, show the traceback too")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for add in (*cli_data.COMMANDS, add_train, *cli_studies.COMMANDS):
        add(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    argv = [str(a) for a in (sys.argv[1:] if argv is None else argv)]
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt as e:  # what was kept and the exact command that resumes (msarnn.interrupts)
        from msarnn.interrupts import interrupt_message

        out = getattr(args, "out", None)
        print(interrupt_message(args.command, argv, None if out is None else str(out), getattr(e, "detail", None)),
              file=sys.stderr)
        return 130
    except _user_errors() as e:  # bad input: the message names the file, field and allowed values
        if args.debug:
            traceback.print_exc()
        print(f"msarnn {args.command}: error: {one_line(e)}", file=sys.stderr)
        return 2


def one_line(e: BaseException) -> str:
    """The error as one line; an OSError as `FILE: REASON`."""
    if isinstance(e, OSError) and e.strerror:
        text = f"{e.filename}: {e.strerror}" if e.filename else e.strerror
    else:
        text = str(e)
    return " ".join(text.split()) or type(e).__name__


def _user_errors() -> tuple[type[BaseException], ...]:
    """Errors that mean bad input (not a bug): reported as one line, exit status 2, no traceback.
    OSError covers the environment the user gave (a folder that cannot be written, a full disk)."""
    from msarnn.checkpoint import CheckpointError
    from msarnn.config import ConfigError
    from robot_hal.loop import ControlRateMismatch
    from robot_hal.real_config import ConfigError as RobotConfigError
    from robot_hal.transport import HardwareFault, HardwareNotConfigured, TransportError
    from robot_hal.urdf_spec import UrdfError
    from robot_hal.zmq_keys import SecurityError
    from dataio.dataset import DatasetError
    from studies.ray_backend import RayUnavailable
    from studies.rerun_log import RerunUnavailable
    from studies.scenario import ScenarioError

    return (RayUnavailable, RerunUnavailable, InputError, ScenarioError, ConfigError, CheckpointError, DatasetError, UrdfError, RobotConfigError, OSError,
            SecurityError, HardwareFault, HardwareNotConfigured, TransportError, ControlRateMismatch)


if __name__ == "__main__":
    sys.exit(main())

"""Ctrl-C that tells the truth: what was kept, and the exact command that resumes.

    stop = StopAtCheckpoint(log)              # in a training loop: Ctrl-C finishes the step, then
    ...  if stop.requested: save a checkpoint; stop.stop_if_requested(f"saved {path}")
    stop.close()                              # the previous SIGINT handler back (@restores_sigint: on errors too)
    print(interrupt_message(argv, args))      # msarnn.cli, on KeyboardInterrupt

`sweep`, `eval` and `demo` continue a folder only with `--resume` (and never with `--overwrite`), so
their resume command is the command with `--resume` added and `--overwrite` removed; `collect`,
`dagger` and `train` continue by themselves, so theirs is the same command. A training run says
which checkpoint it saved, or that none was saved yet (the same command then starts at step 0).
"""
from __future__ import annotations

import functools
import shlex
import signal
import threading
from typing import Callable

RESUME_WITH_FLAG = ("eval", "sweep", "demo")
RESUME_AS_IS = ("collect", "dagger", "train")


class Interrupted(KeyboardInterrupt):
    """A Ctrl-C that stopped at a safe point; `detail` says what was kept."""

    def __init__(self, detail: str) -> None:
        super().__init__(detail)
        self.detail = detail


class StopAtCheckpoint:
    """The first SIGINT asks the loop to stop after the current step (it saves a checkpoint and calls
    `stop_if_requested`); a second one stops at once, losing the steps since the last checkpoint.
    Installed only in the main thread (elsewhere `requested` stays False and Ctrl-C is Python's)."""

    def __init__(self, log: Callable[[str], None] = print) -> None:
        self.requested = False
        self.log = log
        self._previous = None
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGINT, self._on_sigint)

    def _on_sigint(self, signum, frame) -> None:
        if self.requested:
            self.close()
            raise KeyboardInterrupt
        self.requested = True
        self.log("Ctrl-C: finishing this step and saving a checkpoint (Ctrl-C again stops at once, "
                 "losing the steps since the last checkpoint)")

    def stop_if_requested(self, detail: str) -> None:
        if self.requested:
            self.close()
            raise Interrupted(detail)

    def close(self) -> None:
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)
            self._previous = None


def restores_sigint(fn: Callable) -> Callable:
    """Decorate a function that makes a StopAtCheckpoint: whatever ends it (an error included), the
    SIGINT handler it found is put back, so no process-wide state outlives the training loop."""
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        main = threading.current_thread() is threading.main_thread()
        previous = signal.getsignal(signal.SIGINT) if main else None
        try:
            return fn(*args, **kwargs)
        finally:
            if previous is not None:
                signal.signal(signal.SIGINT, previous)
    return wrapper


def resume_command(command: str, argv: list[str]) -> str | None:
    """The exact command line that continues an interrupted `msarnn ARGV`; None if `command` does not resume."""
    if command in RESUME_WITH_FLAG:
        args = [a for a in argv if a != "--overwrite"]
        if "--resume" not in args:
            args.append("--resume")
        return shlex.join(["msarnn", *args])
    if command in RESUME_AS_IS:
        return shlex.join(["msarnn", *argv])
    return None


def interrupt_message(command: str, argv: list[str], out: str | None = None, detail: str | None = None) -> str:
    """The line printed on Ctrl-C (module docstring); `out` is a training run's folder."""
    cmd = resume_command(command, argv)
    if cmd is None:
        return f"interrupted; `msarnn {command}` does not resume: run it again to start over"
    if command == "train" and detail is None:
        from msarnn.checkpoint import step_checkpoints

        saved = step_checkpoints(out) if out else []
        detail = (f"the newest checkpoint is {saved[-1]}; the steps after it are lost" if saved else
                  "no checkpoint was saved yet: the same command starts again from step 0")
    return f"interrupted{'; ' + detail if detail else ''}; resume with: {cmd}"

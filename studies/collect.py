"""Collect expert demonstrations: `msarnn collect --task TASK --episodes N --out DIR [--workers K] [--seed S]`.

Attempt a = 0, 1, 2, ... runs the task's scripted expert in the nominal visual condition from the
taught lateral start `TAUGHT_LATERAL[a % 3]` at `start_distance` (0.5 m), with the task's objects at
the taught placement `TAUGHT_PLACEMENT[(a // 3) % 3]` (a lateral offset, independent of the start:
3 starts × 3 placements, so 54 episodes are 6 of each pair, each with the task's own jitter on
top), with world seed `episode_seed(seed, a)`. `placements="fixed"` keeps every object at its
nominal place (the layout of datasets collected before 2026-12-15); `placements="continuous"` keeps the
three taught starts but draws each attempt's object offset uniformly over the taught range
[−5, +5] cm (seeded by the collection seed and the attempt), so no scene cue but the object itself
tells where it is — the start/placement confound of three discrete placements removed; `placements="wide"`
draws the start too (uniform over the taught starts' range) and the object offset over twice the taught
range (±10 cm), independently, so the object moves in the image about as far as the starts move the table. Each episode also records the
image positions of the task's keypoints (`keypoints_px`, twin-only) at every observation. Successful attempts (final stage reached) are written as
`DIR/episode_{a:06d}.npz` (dataio.dataset, atomic); every attempt — kept or not — is appended to
`DIR/attempts.jsonl` (flushed) so failures are counted and reported. The dataset is the N
successful attempts with the smallest indices, whatever the number of workers, so the same seed
gives the same dataset. A killed collection restarted with the same arguments skips the attempts
already recorded (files on disk or lines in attempts.jsonl) and continues: nothing is lost and no
half-written episode remains (writes go to a temporary file first). On a resume every episode file
already there is validated: one that does not load (truncated, corrupt) is not counted as kept but
renamed aside to `episode_XXXXXX.npz.bad` (never deleted) and its attempt runs again. A folder of
another collection (other task, seed or start distance), or one already holding more kept episodes
than asked for, is refused before anything runs.

As in the paper, demonstrations come from the taught starts and the nominal condition only: visual
disturbances, unseen starts and longer start distances are for evaluation, never training data.

How it runs: an attempt is an `Attempt` = episode spec (a scenario-like `EpisodeSpec`: task, world
seed, start, placement; `attempt_spec`, with the attempt's seeded layout, start distance and tempo drawn in
studies.attempt_draws) × policy ("expert", or studies.dagger's learner-then-expert)
× recorder (`EpisodeWriter`: what is written per step). `run_attempts` puts attempts on the job loop
that sweeps use (studies.jobs.run_jobs, a process pool), and each runs in the one episode runner,
studies.rollout.run_scenario_episode; studies.dagger uses the same loop with its own attempts.
"""
from __future__ import annotations

import json
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from dataio.dataset import (SCHEMA_VERSION, SELF_MASK_FILE, DatasetError, Episode, episode_path, list_episodes,
                            load_episode, write_episode, write_self_mask)
from dataio.errors import InputError
from dataio.progress import progress
from sim.tasks import TASK_REGISTRY, Task, TaskConfig
from dataio.atomic import atomic_write_text
from dataio.fingerprint import fingerprint_differences
from dataio.jsonl import append_record, open_log, repair_cut_line
from studies.jobs import executor, run_jobs
from studies.scenario import EpisodeSpec
from sim.tempo import CRUISE_SPEED, MAX_STOP_OFFSET, check_cruise_speed
from studies.attempt_draws import (HORIZON, MAX_OBJECT_JITTER, PLACEMENTS, TEMPOS, WIDE_PLACEMENT,  # noqa: F401
                                   PacedExpert, attempt_layout, attempt_spec, attempt_variation, checked_object_jitter,
                                   episode_seed)

#: the largest --start-jitter [m]. With the default 0.5 m start, ±0.15 keeps it a "50 cm" start; wider
#: ranges (e.g. 0.6 ± 0.25: drives of 0.35-0.85 m) teach a drive whose length only the images tell, and
#: still keep the 100 and 150 cm distances out of the training data (docs/model.md)
MAX_START_JITTER = 0.35
#: a jittered start range stays below this [m]: the 100 and 150 cm distance studies' starts never in training data
MAX_JITTERED_START = 0.9
MAX_HORIZON = 2000
ATTEMPTS_FILE = "attempts.jsonl"
SETTINGS_FILE = "collect.json"


def package_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("stereo-msarnn")
    except PackageNotFoundError:  # running from a source tree without installation
        return "0+unknown"


@dataclass(frozen=True)
class EpisodeWriter:
    """The recorder of a collection attempt (studies.rollout): both images, the motor vector, the
    commanded target and the stage flags after every step, and the task keypoints' image positions at
    every observation; written as `out_dir/episode_{index:06d}.npz` (dataio.dataset, atomic) when the
    episode succeeds, with `extra_meta` merged into its metadata. `anchor_keypoints`: the task's anchor
    keypoints recorded after its keypoints (Task.anchor_keypoints; `collect --anchor-keypoints`)."""

    out_dir: str
    index: int
    collection_seed: int
    extra_meta: dict = field(default_factory=dict)
    anchor_keypoints: bool = False

    def open(self, world) -> "_Recording":
        return _Recording(self, world)


class _Recording:
    """One episode's rows for an EpisodeWriter (the recorder protocol of studies.rollout)."""

    def __init__(self, writer: EpisodeWriter, world) -> None:
        self.writer, self.world = writer, world
        self.lefts, self.rights, self.motors, self.targets, self.stages, self.keypoints = [], [], [], [], [], []

    def wrap(self, policy):
        from studies.rollout import KeypointRecorder

        return KeypointRecorder(policy, self.world, self.keypoints, anchors=self.writer.anchor_keypoints)

    def on_step(self, t, obs, action, res, flags) -> None:
        self.lefts.append(obs.left)
        self.rights.append(obs.right)
        self.motors.append(obs.motor)
        self.targets.append(action.target)
        self.stages.append(flags)

    def close(self, ep) -> None:
        if not ep.success:
            return
        w, world = self.writer, self.world
        meta = {
            "schema_version": SCHEMA_VERSION,
            "package_version": package_version(),
            "task": world.task.name,
            "seed": world.config.seed,
            "collection_seed": w.collection_seed,
            "attempt": w.index,
            "stage_names": list(ep.stage_names),
            "control_rate_hz": 1.0 / world.robot.control_period,  # the rate the robot ran at
            "task_settings": world.task.settings(),
            "success": True,
            "condition": "nominal",
            **({"anchor_keypoints": int(len(world.task.anchor_keypoints()))} if w.anchor_keypoints else {}),
            **w.extra_meta,
        }
        write_episode(
            episode_path(w.out_dir, w.index),
            Episode(np.stack(self.lefts), np.stack(self.rights), np.stack(self.motors), np.stack(self.targets),
                    np.stack(self.stages), meta, keypoints_px=np.stack(self.keypoints).astype(np.float32)),
        )


@dataclass(frozen=True)
class Attempt:
    """One collection attempt as a job: `spec` (the episode) × `policy` ("expert", or an object that
    builds one in the worker, studies.dagger.Takeover) × `recorder`; `index` keys it in the attempts
    log and `log` adds fields to its line there."""

    index: int
    spec: EpisodeSpec
    recorder: EpisodeWriter
    policy: Any = "expert"
    log: dict = field(default_factory=dict)


def run_attempt(attempt: Attempt) -> dict:
    """Run one attempt (in a worker) with the one episode runner; returns its attempts-log record,
    with the fingerprint of its episode spec (studies.provenance)."""
    from studies.provenance import episode_fingerprint
    from studies.rollout import run_scenario_episode

    rec = run_scenario_episode(attempt.spec, attempt.policy, recorder=attempt.recorder, visuals=False)
    return {"attempt": attempt.index, "seed": attempt.spec.seed, "success": rec["success"], "stages": rec["stages"],
            "n_clipped": rec["clipped"], "n_refused": rec["refused"], "wall_s": rec["duration_s"], **attempt.log,
            "fingerprints": {"episode": episode_fingerprint(attempt.spec)}}


def check_attempt_log(log: Path, make_attempt: Callable[[int], Attempt]) -> None:
    """Refuse (InputError, one line) a resume whose attempts log holds an attempt recorded for another
    episode than this run's attempt of the same index (the code or the settings changed since)."""
    from studies.provenance import episode_fingerprint

    if not log.exists():
        return
    for no, line in enumerate(log.read_bytes().decode("utf-8", "replace").splitlines(), start=1):
        try:
            rec = json.loads(line)
            a, then = int(rec["attempt"]), rec["fingerprints"]["episode"]
        except (json.JSONDecodeError, TypeError, KeyError, ValueError):  # older lines carry no fingerprints
            continue
        now = episode_fingerprint(make_attempt(a).spec)
        if then != now:
            raise InputError(f"{log}:{no}: attempt {a} was recorded for episode {then}, this run's attempt {a} is {now} "
                             f"(the project changed since); use another --out")


def run_attempts(make_attempt: Callable[[int], Attempt], done: dict[int, bool], episodes: int, max_attempts: int,
                 log_path: Path, workers: int, bar) -> None:
    """Attempts 0, 1, ... (up to `max_attempts`) not yet in `done`, on the sweeps' job loop
    (studies.jobs), while the recorded successes plus the running attempts fall short of `episodes`;
    each result goes into `done` and, at once, into `log_path` (so a killed run resumes)."""
    attempts = iter(range(max_attempts))

    def next_job(running: int):
        if sum(done.values()) + running >= episodes:
            return None
        a = next((a for a in attempts if a not in done), None)
        return None if a is None else (run_attempt, (make_attempt(a),), a)

    pool, workers = executor("pool", max(1, workers))
    with open_log(log_path) as log, pool:
        def done_(a: int, rec: dict) -> None:
            done[a] = rec["success"]
            append_record(log, rec)
            if rec["success"]:
                bar.set_postfix_str(f"attempt {a} ok ({rec['wall_s']:.1f}s)", refresh=False)
                bar.update(1)
            else:  # shown at once: failures are rare and worth a line
                bar.set_postfix_str(f"attempt {a} FAILED {rec['stages']}")

        run_jobs(pool, next_job, done_, in_flight=workers)


def _recorded(out: Path, task: str) -> tuple[dict[int, bool], list[str]]:
    """Attempt index -> success, from attempts.jsonl and the episode files on disk, and the notes of
    what was set aside. A success counts only with a valid episode file of `task`; a file that does
    not load is renamed to *.npz.bad (its attempt runs again); a file of another task is an error."""
    done: dict[int, bool] = {}
    notes: list[str] = []
    log = out / ATTEMPTS_FILE
    if log.exists():
        for line in log.read_bytes().decode("utf-8", "replace").splitlines():
            try:
                rec = json.loads(line)
                attempt, success = rec["attempt"], rec["success"]
            except (json.JSONDecodeError, TypeError, KeyError):  # a line cut by a kill: that attempt runs again
                continue
            if isinstance(attempt, int) and not isinstance(attempt, bool) and attempt >= 0 and isinstance(success, bool):
                done[attempt] = success
    files = {}
    for f in out.glob("episode_*.npz"):
        index = f.stem.split("_", 1)[1]
        if index.isdigit():
            files[int(index)] = f
    for attempt, f in sorted(files.items()):
        try:
            meta = load_episode(f).meta
        except DatasetError as e:
            bad = f.with_name(f.name + ".bad")
            os.replace(f, bad)
            notes.append(f"set aside {bad.name} ({e}); attempt {attempt} runs again")
            done.pop(attempt, None)
            continue
        if meta.get("task") != task:
            raise InputError(f"{f}: an episode of task {meta.get('task')!r} in a collection of task {task!r}; "
                             f"use another --out")
        done[attempt] = True
    for attempt in [a for a, ok in done.items() if ok and a not in files]:
        done.pop(attempt)  # logged as kept but its file is gone: run it again
    return done, notes


def write_start_self_mask(out: str | Path) -> Path:
    """`out/self_mask.npz` (dataio.dataset.write_self_mask): where the robot sees its own body in its start frames
    (the home arm; the base's place does not change it), rendered by the twin at the cameras' image size."""
    from robot_hal.pybullet_robot import PyBulletRobot

    robot = PyBulletRobot(render=True)
    try:
        robot.reset()
        return write_self_mask(out, robot.self_mask())
    finally:
        robot.close()


def collect(task: str, episodes: int, out: str | Path, workers: int = 1, seed: int = 0,
            start_distance: float = 0.5, max_attempts_factor: float = 2.0, quiet: bool = False,
            placements: str = "taught", tempo: str = "fixed", start_jitter: float = 0.0,
            horizon: int = HORIZON, stop_jitter: float = 0.0, object_jitter: float | None = None,
            cruise_speed: tuple[float, float] | None = None, anchor_keypoints: bool = False) -> dict:
    """Collect `episodes` successful expert demonstrations of `task` into `out`; returns a summary dict.
    `object_jitter` [m]: the half-width of each task object's (x, y) draw (None: the task's nominal, as
    the scenario files' nominal condition).
    `horizon`: control steps per episode (longer drives need more than the default 150; an attempt
    the expert does not finish inside it fails and is not kept). `stop_jitter` [m]: a cruise's stop
    offset is drawn in ±this per attempt (sim.tempo; cruise tempos only). `cruise_speed` (lo, hi) [m/s]: the
    range a cruise's speed is drawn from (None: sim.tempo.CRUISE_SPEED; cruise tempos only). `anchor_keypoints`:
    record the task's anchor keypoints after its keypoints (Task.anchor_keypoints; a task without any is refused)."""
    if task not in TASK_REGISTRY:
        raise InputError(f"--task {task!r}: allowed {sorted(TASK_REGISTRY)}")
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise InputError(f"--episodes {episodes!r}: allowed an integer >= 1")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise InputError(f"--workers {workers!r}: allowed an integer >= 1")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise InputError(f"--seed {seed!r}: allowed an integer >= 0")
    if isinstance(horizon, bool) or not isinstance(horizon, int) or not 1 <= horizon <= MAX_HORIZON:
        raise InputError(f"--horizon {horizon!r}: allowed an integer 1 .. {MAX_HORIZON}")
    try:
        TaskConfig(start_distance=start_distance)
    except (TypeError, ValueError) as e:
        raise InputError(f"--start-distance {start_distance!r}: {e}") from None
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: is a file; allowed: a dataset folder (created when missing)")
    if placements not in PLACEMENTS:
        raise InputError(f"--placements {placements!r}: allowed {list(PLACEMENTS)}")
    if tempo not in TEMPOS:
        raise InputError(f"--tempo {tempo!r}: allowed {list(TEMPOS)}")
    if isinstance(start_jitter, bool) or not isinstance(start_jitter, (int, float)) or not 0 <= start_jitter <= MAX_START_JITTER:
        raise InputError(f"--start-jitter {start_jitter!r}: allowed 0 .. {MAX_START_JITTER} m")
    if start_jitter > 0 and start_distance + start_jitter >= MAX_JITTERED_START:
        raise InputError(f"--start-distance {start_distance} + --start-jitter {start_jitter} reaches "
                         f"{start_distance + start_jitter:.2f} m: allowed a jittered range below {MAX_JITTERED_START} m "
                         f"(the 100 and 150 cm distance studies' starts stay out of training data)")
    if isinstance(stop_jitter, bool) or not isinstance(stop_jitter, (int, float)) or not 0 <= stop_jitter <= MAX_STOP_OFFSET:
        raise InputError(f"--stop-jitter {stop_jitter!r}: allowed 0 .. {MAX_STOP_OFFSET} m")
    if stop_jitter > 0 and not tempo.startswith("cruise"):
        raise InputError(f"--stop-jitter {stop_jitter} with --tempo {tempo}: allowed only with a cruise "
                         f"(--tempo cruise or cruise-set-off)")
    if cruise_speed is not None:
        if not tempo.startswith("cruise"):
            raise InputError(f"--cruise-speed {cruise_speed} with --tempo {tempo}: allowed only with a cruise "
                             f"(--tempo cruise or cruise-set-off)")
        try:
            cruise_speed = check_cruise_speed(cruise_speed)
        except ValueError as e:
            raise InputError(f"--cruise-speed: {e}") from None
    object_jitter = checked_object_jitter(object_jitter)
    with_anchors = sorted(n for n, c in TASK_REGISTRY.items() if c.anchor_keypoints is not Task.anchor_keypoints)
    if anchor_keypoints and task not in with_anchors:
        raise InputError(f"--anchor-keypoints with --task {task}: allowed only for a task with anchor keypoints "
                         f"({with_anchors})")
    try:
        TaskConfig(start_distance=start_distance - start_jitter)
        TaskConfig(start_distance=start_distance + start_jitter)
    except (TypeError, ValueError) as e:
        raise InputError(f"--start-distance {start_distance} ± --start-jitter {start_jitter}: {e}") from None
    from studies.provenance import policy_fingerprint

    settings = {"task": task, "seed": seed, "start_distance": start_distance, "horizon": horizon,
                "placements": placements}
    if tempo != "fixed" or start_jitter > 0:  # keys only when used: older collections' settings stay equal
        settings |= {"tempo": tempo, "start_jitter": float(start_jitter)}
    if stop_jitter > 0:
        settings["stop_jitter"] = float(stop_jitter)
    if object_jitter is not None:
        settings["object_jitter"] = object_jitter
    if cruise_speed is not None and cruise_speed != CRUISE_SPEED:
        settings["cruise_speed"] = list(cruise_speed)
    if anchor_keypoints:
        settings["anchor_keypoints"] = True
    fingerprints = {"policy": policy_fingerprint("expert")}
    sfile = out / SETTINGS_FILE
    if sfile.exists():
        try:
            old = json.loads(sfile.read_bytes().decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as e:
            raise InputError(f"{sfile}: not a collection settings file ({e}); use another --out") from None
        keys = [*settings, *(k for k in ("tempo", "start_jitter", "stop_jitter", "object_jitter", "cruise_speed", "anchor_keypoints") if isinstance(old, dict) and k in old and k not in settings)]
        if not isinstance(old, dict) or {k: old.get(k) for k in keys} != settings:
            raise InputError(f"{out}: holds a collection made with {old}; asked for {settings}. Use another --out.")
        then = old.get("fingerprints") if isinstance(old.get("fingerprints"), dict) else fingerprints  # older: unchecked
        if then != fingerprints:
            raise InputError(f"{out}: holds a collection whose expert differs "
                             f"({'; '.join(fingerprint_differences(then, fingerprints))}); use another --out")
    elif out.is_dir() and any(out.glob("episode_*.npz")):
        raise InputError(f"{out}: holds episode files but no {SETTINGS_FILE}, so not a collection this command made; "
                         f"use another --out")
    repair_cut_line(out / ATTEMPTS_FILE, note=lambda line: print(f"[collect] {line}", file=sys.stderr))
    make_attempt = _attempt_maker(task, out, seed, start_distance, placements, tempo, float(start_jitter), horizon,
                                  float(stop_jitter), object_jitter, cruise_speed or CRUISE_SPEED, bool(anchor_keypoints))
    check_attempt_log(out / ATTEMPTS_FILE, make_attempt)
    done, notes = _recorded(out, task) if out.is_dir() else ({}, [])
    for note in notes:
        print(f"[collect] {out}: {note}", file=sys.stderr)
    if sum(done.values()) > episodes:
        raise InputError(f"{out} already holds {sum(done.values())} kept episodes, more than --episodes {episodes}; "
                         f"ask for at least that many or use another --out (nothing is deleted)")
    out.mkdir(parents=True, exist_ok=True)
    if not sfile.exists():
        atomic_write_text(sfile, json.dumps(settings | {"fingerprints": fingerprints}, indent=2))
    if not (out / SELF_MASK_FILE).exists():
        write_start_self_mask(out)
    kept_before = {a for a, ok in done.items() if ok}
    max_attempts = int(np.ceil(episodes * max_attempts_factor)) + 5

    bar = progress(episodes, f"collect {task}", initial=min(sum(done.values()), episodes), unit="ep", disable=quiet)
    t0 = time.perf_counter()

    run_attempts(make_attempt, done, episodes, max_attempts, out / ATTEMPTS_FILE, workers, bar)
    bar.close()
    # the dataset is the `episodes` successful attempts with the smallest indices
    kept = sorted(a for a, ok in done.items() if ok)
    for extra in kept[episodes:]:  # surplus of parallel workers, written by this run (never an earlier file)
        if extra not in kept_before:
            episode_path(out, extra).unlink(missing_ok=True)
    kept = kept[:episodes]
    failed = sorted(a for a, ok in done.items() if not ok and (not kept or a < kept[-1]))
    summary = {
        "task": task, "kept": len(kept), "requested": episodes, "failed_attempts": failed,
        "attempts": len(kept) + len(failed), "wall_s": round(time.perf_counter() - t0, 1), "out": str(out),
    }
    if notes:
        summary["set_aside"] = notes
    if len(kept) < episodes:
        summary["error"] = f"only {len(kept)} of {episodes} attempts succeeded within {max_attempts} attempts"
    return summary


def _attempt_maker(task: str, out: Path, seed: int, start_distance: float, placements: str, tempo: str = "fixed",
                   start_jitter: float = 0.0, horizon: int = HORIZON, stop_jitter: float = 0.0,
                   object_jitter: float | None = None,
                   cruise_speed: tuple[float, float] = CRUISE_SPEED,
                   anchor_keypoints: bool = False) -> Callable[[int], Attempt]:
    varied = tempo != "fixed" or start_jitter > 0  # else the attempts (and files) of collections made before

    def make_attempt(a: int) -> Attempt:
        distance, pace = attempt_variation(a, seed, start_distance, tempo, start_jitter, stop_jitter, cruise_speed)
        spec = attempt_spec(task, a, seed, distance, *attempt_layout(a, placements, seed), horizon=horizon,
                            object_jitter=object_jitter)
        meta = {"tempo": pace.to_dict(), "start_distance": distance} if varied else {}
        return Attempt(a, spec, EpisodeWriter(str(out), a, seed, extra_meta=meta, anchor_keypoints=anchor_keypoints),
                       policy="expert" if pace.fixed else PacedExpert(pace), log=meta)
    return make_attempt


def check_dataset(data_dir: str | Path) -> list[str]:
    """Validate every episode file in a folder; returns the list of problems (empty when all good)."""
    from dataio.dataset import DatasetError, load_episode

    problems = []
    for f in list_episodes(data_dir):
        try:
            load_episode(f)
        except DatasetError as e:
            problems.append(str(e))
    return problems

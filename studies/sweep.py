"""Sweeps: scenarios × policies × episodes on a process pool (or Ray), resumable, one twin per worker.

    rows = run_sweep("scenarios/sweeps/table3.toml", out="runs/table3", workers=2, resume=False)
    rows = run_sweep(..., backend="ray", address=None)   # the same jobs as Ray tasks (studies.ray_backend)

Each finished episode is appended to `OUT/episodes.jsonl` (flushed and fsynced) as it finishes;
`OUT/sweep.json` records the resolved sweep. A killed sweep restarted with `resume=True` runs only
the episodes not yet recorded — keyed by (task, condition, policy, episode) — and, since every
episode is a pure function of its scenario seed and index, ends with the same results as an
uninterrupted sweep. At the end the report (`studies.report.write_report`) is written: report.md,
report.png, summary.json. Backends: "pool" (default; a spawn-context ProcessPoolExecutor on this
machine) or "ray" (`studies.ray_backend.RayExecutor`: local Ray, or the cluster at `address`); only
where the jobs run differs — records, episodes.jsonl and resume are the same code.
"""
from __future__ import annotations

import json
import sys
from dataclasses import dataclass, replace
from pathlib import Path

from dataio.atomic import atomic_write_text
from dataio.errors import InputError
from dataio.progress import progress
from dataio.jsonl import append_record, open_log
from studies.jobs import BACKENDS, executor, run_jobs
from studies.report import EPISODES_FILE, load_episodes, write_report
from studies.scenario import EpisodeSpec, ScenarioError, load_sweep



@dataclass(frozen=True)
class Job:
    spec: EpisodeSpec
    policy_ref: str
    policy_name: str

    @property
    def key(self) -> tuple:
        return (self.spec.task, self.spec.scenario, self.policy_name, self.spec.episode)


def sweep_jobs(sweep) -> list[Job]:
    """Every episode of the sweep, scenario-major then policy then episode index."""
    jobs = []
    for scenario, policy in sweep.runs():
        ref = policy.for_task(scenario.task)
        for i in range(scenario.episodes):
            jobs.append(Job(scenario.episode(i), ref, policy.name))
    return jobs


def _run_job(spec_dict: dict, policy_ref: str, policy_name: str, base: str, video: str | None,
             trace: str | None = None, rerun: str | None = None) -> dict:
    import torch

    torch.set_num_threads(1)  # one core per worker: the pool is the parallelism
    from studies.rollout import run_scenario_episode

    spec = EpisodeSpec.from_dict(spec_dict)
    recorder = None
    if rerun is not None:  # a Rerun recording of the episode (studies.rerun_log)
        from studies.rerun_log import RerunRecorder

        recorder = RerunRecorder(rerun, spec.task, title=f"{spec.label} {policy_name} #{spec.episode}")
    rec = run_scenario_episode(spec, policy_ref, policy_name, video_path=video, base=Path(base), trace_path=trace,
                               recorder=recorder)
    return rec | {"rerun": rerun} if rerun is not None else rec


def check_policies(sweep) -> None:
    """Load and check every policy checkpoint of the sweep for every scenario it runs (studies.policies.check_policy)."""
    from studies.policies import check_policy

    base, cache = Path(sweep.path).resolve().parent, {}
    for scenario, policy in sweep.runs():
        check_policy(policy.for_task(scenario.task), scenario.task, base,
                     where=f"scenario {scenario.path} (policy {policy.name!r})", _cache=cache)


def _fingerprints(sweep, jobs: list[Job], base: Path) -> tuple[dict, dict, dict]:
    """(study {path, fingerprint}, (task, policy name) -> policy fingerprint, job key -> record fingerprints)."""
    from studies.provenance import episode_fingerprint, policy_fingerprint, study_fingerprint

    study = {"path": str(sweep.path), "name": sweep.name, "fingerprint": study_fingerprint(sweep)}
    by_ref: dict[str, str] = {}
    policies, per_job = {}, {}
    for j in jobs:
        if j.policy_ref not in by_ref:
            by_ref[j.policy_ref] = policy_fingerprint(j.policy_ref, base)
        policies[(j.spec.task, j.policy_name)] = by_ref[j.policy_ref]
        per_job[j.key] = {"policy": by_ref[j.policy_ref], "episode": episode_fingerprint(j.spec),
                          "study": study["fingerprint"]}
    return study, policies, per_job


def _check_folder(out: Path, fps: tuple, allowed: set[str]) -> None:
    """Before a resume: repair a cut-off last record, then refuse a folder of another run (studies.provenance)."""
    from dataio.jsonl import repair_cut_line
    from studies.provenance import check_resume

    log_path = out / EPISODES_FILE
    repair_cut_line(log_path, note=lambda line: print(line, file=sys.stderr, flush=True))
    folder_study, meta = None, {}
    if (out / "sweep.json").is_file():
        try:
            meta = json.loads((out / "sweep.json").read_text())
            folder_study = meta.get("study")
        except (json.JSONDecodeError, UnicodeDecodeError, AttributeError):
            folder_study, meta = None, {}
    study, policies, per_job = fps
    if folder_study is None and meta.get("name") not in (None, study["name"]):  # a folder from before fingerprints
        raise InputError(f"{out}: cannot resume: it holds sweep {meta.get('name')!r} ({meta.get('sweep')}), this run is "
                         f"{study['name']!r} ({study['path']}); use another --out, or --overwrite")
    if isinstance(folder_study, dict) and folder_study.get("fingerprint") not in (None, study["fingerprint"]):
        raise InputError(f"{out}: cannot resume: it holds study {folder_study.get('path')} ({folder_study.get('fingerprint')}), "
                         f"this run is {study['path']} ({study['fingerprint']}); use another --out, or --overwrite")
    if not log_path.exists():
        return
    records = load_episodes(out)
    unchecked = check_resume(out, records, study, policies, allowed,
                             {k: v["episode"] for k, v in per_job.items()}, folder_study if isinstance(folder_study, dict) else None)
    if unchecked:
        print(f"{log_path}: {unchecked} records carry no fingerprints (written before they existed): not checked",
              file=sys.stderr, flush=True)


def _key(rec: dict) -> tuple:
    return (rec["task"], rec["condition"], rec["policy"], rec["episode"])


def select_policies(sweep, names: list[str] | None):
    """The sweep with only the named policies (file order kept); None keeps them all. An unknown
    name is an error naming the sweep file and the policies it has."""
    if not names:
        return sweep
    have = [p.name for p in sweep.policies]
    unknown = [n for n in names if n not in have]
    if unknown:
        raise ScenarioError(sweep.path, "policies", f"no policy named {', '.join(map(repr, unknown))}; "
                                                    f"this sweep has {', '.join(map(repr, have))}")
    return replace(sweep, policies=tuple(p for p in sweep.policies if p.name in names))


def run_sweep(sweep_path, out: str | Path, workers: int | None = None, resume: bool = False,
              episodes: int | None = None, videos: int = 0, quiet: bool = False, title: str | None = None,
              policies: list[str] | None = None, traces: bool = False, backend: str = "pool",
              address: str | None = None, others: tuple[str, ...] = (), reruns: int = 0):
    """Run (or resume) a sweep (a file path or a loaded `studies.scenario.Sweep`) into `out`;
    `videos` = how many episodes (the first jobs) also write an MP4 under OUT/videos; `policies`
    restricts the run to the named policies (the report covers every record in `out`); `traces`
    writes each episode's per-step arrays (points, motor-LSTM state) to OUT/traces/<episode>.npz.
    `backend` "pool" or "ray"; `address` (Ray only): None starts a local Ray instance, "auto" or
    "ray://HOST:10001" joins a cluster; `workers` then defaults to the CPUs Ray reports. A resume checks
    the folder's fingerprints first (studies.provenance); `others`: policy names another study of the
    same file put into `out` (the demo's sweeps share one folder). `reruns`: how many episodes (the first
    jobs) also write a Rerun recording, OUT/rerun/<episode>.rrd (studies.rerun_log)."""
    if backend not in BACKENDS:
        raise ValueError(f"--backend {backend!r}: allowed {list(BACKENDS)}")
    if address is not None and backend != "ray":
        raise ValueError(f"--address {address!r} is for --backend ray only")
    sweep = load_sweep(sweep_path) if isinstance(sweep_path, (str, Path)) else sweep_path
    allowed = {p.name for p in sweep.policies} | set(others)
    sweep = select_policies(sweep, policies)
    sweep_path = sweep.path
    if episodes is not None:
        sweep = type(sweep)(path=sweep.path, name=sweep.name, description=sweep.description,
                            scenarios=tuple(s.with_episodes(episodes) for s in sweep.scenarios),
                            policies=sweep.policies, episodes=episodes)
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise InputError(f"workers {workers!r} is not allowed; allowed: an integer >= 1 (or None: the CPU count)")
    if reruns:
        from studies.rerun_log import require_rerun

        require_rerun()  # before any episode runs
    check_policies(sweep)  # every checkpoint of every policy, against its scenarios' tasks, before any episode
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    log_path = out / EPISODES_FILE
    if log_path.exists() and log_path.stat().st_size > 0 and not resume:
        raise FileExistsError(f"{out} already holds {EPISODES_FILE}; pass --resume to continue it or use another --out")
    jobs = sweep_jobs(sweep)
    fps = _fingerprints(sweep, jobs, Path(sweep_path).resolve().parent)
    if resume:
        _check_folder(out, fps, allowed)
    study, policy_fps, job_fps = fps
    meta = {"sweep": str(Path(sweep_path).resolve()), "name": sweep.name, "study": study,
            "scenarios": [s.resolved() | {"_path": str(s.path)} for s in sweep.scenarios],
            "policies": [{"name": p.name, "path": p.path, "per_task": dict(p.per_task)} for p in sweep.policies],
            "policy_fingerprints": {f"{t}/{n}": fp for (t, n), fp in policy_fps.items()}}
    atomic_write_text(out / "sweep.json", json.dumps(meta, indent=2, default=str))

    done = {_key(r) for r in load_episodes(out)} if log_path.exists() else set()
    todo = [j for j in jobs if j.key not in done]
    pool, workers = executor(backend, workers, address)
    bar = progress(len(jobs), f"sweep {sweep.name}", initial=len(jobs) - len(todo), unit="ep", disable=quiet)
    video_dir = out / "videos"
    base = str(Path(sweep_path).resolve().parent)
    it = iter(todo)
    position = {j.key: n for n, j in enumerate(jobs)}

    def next_job(_running: int):
        job = next(it, None)
        if job is None:
            return None
        name = f"{job.spec.task}_{job.spec.scenario}_{job.policy_name}_{job.spec.episode:03d}".replace("/", "-")
        video = str(video_dir / f"{name}.mp4") if position[job.key] < videos else None
        trace = str(out / "traces" / f"{name}.npz") if traces else None
        rerun = str(out / "rerun" / f"{name}.rrd") if position[job.key] < reruns else None
        return _run_job, (job.spec.to_dict(), job.policy_ref, job.policy_name, base, video, trace, rerun), job

    with open_log(log_path) as log, pool:
        def done_(job: Job, rec: dict) -> None:
            append_record(log, rec | {"fingerprints": job_fps[job.key]})
            bar.set_postfix_str(f"{job.spec.task}/{job.spec.scenario}/{job.policy_name} #{job.spec.episode}: "
                                f"{'ok' if rec['success'] else 'fail'}", refresh=False)
            bar.update(1)

        run_jobs(pool, next_job, done_, in_flight=2 * workers)  # two jobs per worker in flight
    bar.close()
    return write_report(out, title=title or f"Sweep {sweep.name}")

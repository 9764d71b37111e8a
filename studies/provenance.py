"""What produced each record of a run folder, and the resume check that compares it with this run.

    fps = {"policy": policy_fingerprint("checkpoints/take_kettle/msa"),     # content hash of the checkpoint
           "episode": episode_fingerprint(spec),                            # of the seeded EpisodeSpec
           "study": file_fingerprint(sweep.path)}                           # of the sweep (or scenario) file
    check_resume(out, records, study=..., policies={name: fp}, allowed=names, episodes={key: fp})

Every record `sweep` and `eval` write carries `fingerprints` = {policy, episode, study}:
  * policy: "expert@VERSION" for the scripted expert (it is code: pinned by the project version), else
    the content hash of the checkpoint folder the reference resolves to (a run folder: its newest
    step), checkpoint.json and weights — not the model card or the optimizer state;
  * episode: the hash of the scenario episode's spec (seed, start, placement, visuals, horizon), so
    an edited scenario file gives other fingerprints for the same episode index;
  * study: the hash of the study file's bytes (the sweep file; for `eval`, the scenario file).
A resume refuses a folder whose records disagree with this run (another study, another checkpoint
under the same path, another policy in an eval folder, an edited scenario) with one line naming the
record and what differs. Records written before fingerprints existed are counted and not checked.
"""
from __future__ import annotations

from pathlib import Path

from dataio.errors import InputError
from dataio.fingerprint import file_fingerprint, folder_fingerprint, project_version, value_fingerprint

# files of a checkpoint folder that do not change what the policy does
NOT_POLICY = ("MODEL_CARD.md", "optimizer.safetensors")


def policy_fingerprint(ref: str, base: Path | None = None) -> str:
    """"expert@VERSION", or the content hash of the checkpoint `ref` resolves to (module docstring)."""
    from studies.policies import EXPERT, resolve_checkpoint

    if ref == EXPERT:
        return f"expert@{project_version()}"
    path = resolve_checkpoint(ref, base)
    if path.is_file():  # a checkpoint.json named directly
        path = path.parent
    steps = sorted((path / "checkpoints").glob("step_*")) if not (path / "checkpoint.json").is_file() else []
    steps = [p for p in steps if (p / "checkpoint.json").is_file() and ".tmp-" not in p.name and ".old-" not in p.name]
    if steps:  # a run folder: its newest step, the one that is loaded
        path = max(steps, key=lambda p: int(p.name.split("_", 1)[1]))
    return folder_fingerprint(path, ignore=NOT_POLICY)


def episode_fingerprint(spec) -> str:
    """Of a studies.scenario.EpisodeSpec (everything the episode is a function of)."""
    return value_fingerprint(spec.to_dict())


def scenario_fingerprint(scenario) -> str:
    """Of a scenario's resolved content without its episode count (what `serve-twin` announces; a
    `--episodes` override serves the same episodes)."""
    return value_fingerprint({k: v for k, v in scenario.resolved().items() if k != "episodes"} | {"task": scenario.task})


def study_fingerprint(sweep) -> str:
    """Of the study file's bytes (a sweep built in code without a file: of its name and scenarios)."""
    path = Path(sweep.path)
    if path.is_file():
        return file_fingerprint(path)
    return value_fingerprint({"name": sweep.name, "scenarios": [str(s.path) for s in sweep.scenarios]})


def check_resume(out: Path, records: list[dict], study: dict, policies: dict[tuple[str, str], str], allowed: set[str],
                 episodes: dict[tuple, str], folder_study: dict | None = None) -> int:
    """Refuse (InputError, one line) a resume of `out` whose `records` disagree with this run:
    `study` {"fingerprint", "path"}; `policies` (task, name) -> fingerprint of the policies this run runs;
    `allowed` every policy name the study may hold (a sweep run with --policies resumes a folder of the
    others); `episodes` job key (task, condition, policy, episode) -> episode fingerprint. Returns how
    many records carried no fingerprints (not checked). `folder_study`: the study sweep.json names."""
    log = out / "episodes.jsonl"
    unchecked = 0
    for n, rec in enumerate(records):
        where = f"{log}:{n + 1} ({rec['task']}/{rec['condition']}/{rec['policy']} episode {rec['episode']})"
        name = rec["policy"]
        if name not in allowed:  # needs no fingerprint: the policy names of an older folder are checked too
            raise InputError(f"{out}: cannot resume: {where} is of policy {name!r}, which this run does not have "
                             f"(it runs {', '.join(sorted({repr(p) for _, p in policies}))}); use another --out, or --overwrite")
        fps = rec.get("fingerprints")
        if not isinstance(fps, dict):
            unchecked += 1
            continue
        if fps.get("study") != study["fingerprint"]:
            then = f"{folder_study['path']}, " if folder_study and folder_study.get("fingerprint") == fps.get("study") else ""
            raise InputError(f"{out}: cannot resume: {where} was recorded by another study ({then}{fps.get('study')}); "
                             f"this run is {study['path']} ({study['fingerprint']}); use another --out, or --overwrite")
        now = policies.get((rec["task"], name))
        if now is not None and fps.get("policy") != now:
            raise InputError(f"{out}: cannot resume: {where}: policy {name!r} was {fps.get('policy')} then, {now} now "
                             f"(ref {rec.get('policy_ref')!r}: the checkpoint changed since it was recorded); "
                             f"use another --out, or --overwrite")
        key = (rec["task"], rec["condition"], name, rec["episode"])
        if key in episodes and fps.get("episode") != episodes[key]:
            raise InputError(f"{out}: cannot resume: {where}: the scenario episode differs "
                             f"({fps.get('episode')} then, {episodes[key]} now; the scenario file changed); "
                             f"use another --out, or --overwrite")
    return unchecked

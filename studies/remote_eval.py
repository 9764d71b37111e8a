"""Closed-loop evaluation through the deployment path: RealRobotDriver -> ZeroMQ -> a robot server.

    rows = run_remote_eval("configs/real_robot.twin.toml", "expert", "scenarios/take_kettle/nominal.toml",
                           out="runs/remote/take_kettle-expert")      # what `msarnn eval --robot` runs

The loop is the ordinary one (robot_hal.loop.run_episode, realtime: paced to the control period on
the monotonic clock) on a RealRobotDriver built from the robot config; the robot is whatever serves
the config's address — here `msarnn serve-twin --scenario FILE`, the twin standing in for the robot.
Each episode is written to OUT/episodes.jsonl as the same record in-process evaluation writes
(studies.rollout.episode_record), plus a `link` entry with the transport's figures; the report follows
(studies.report.write_report). Stage results and the TCP path come from the twin's twin-only fields
(a real robot has no such oracle: there the episode records hold the loop's own figures only).

Policies: a checkpoint runs here, on the policy computer. "expert" is the task's scripted expert,
which reads privileged simulator state: the twin server steps it on its side and sends its target
(twin-only `privileged` request); the target then takes the same path as any policy's (driver
safety -> network -> the robot's safety and servo).
"""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

from robot_hal.loop import PolicyAction, run_episode
from dataio.atomic import atomic_write_text
from dataio.jsonl import append_record, open_log, repair_cut_line
from robot_hal.real_driver import HardwareFault, HardwareNotConfigured, RealRobotDriver
from studies.report import EPISODES_FILE, load_episodes, write_report
from studies.policies import EXPERT, load_policy, policy_name as default_name
from studies.rollout import episode_record
from studies.provenance import check_resume, episode_fingerprint, policy_fingerprint, scenario_fingerprint, study_fingerprint
from studies.scenario import ScenarioError, Sweep, load_scenario


class PrivilegedExpert:
    """Twin-only: the twin server's scripted expert as a policy (one `privileged` request per step)."""

    def __init__(self, driver: RealRobotDriver) -> None:
        self.driver = driver

    def reset(self) -> None:
        pass  # the server builds the expert afresh for every episode

    def step(self, obs) -> PolicyAction:
        return PolicyAction(target=self.driver.transport.privileged_target() + self.driver.offsets, info={})


def _summary(values: list[float]) -> dict:
    a = np.asarray(values, dtype=np.float64) * 1e3
    if a.size == 0:
        return {"n": 0}
    return {"n": int(a.size), "p50_ms": round(float(np.median(a)), 3), "p99_ms": round(float(np.percentile(a, 99)), 3),
            "max_ms": round(float(a.max()), 3)}


def run_remote_eval(robot_config: str | Path, policy_ref: str, scenario_path: str | Path, out: str | Path,
                    episodes: int | None = None, resume: bool = False, quiet: bool = False,
                    policy_name: str | None = None):
    scn = load_scenario(scenario_path)
    if episodes is not None:
        scn = scn.with_episodes(episodes)
    out = Path(out)
    log_path = out / EPISODES_FILE
    if log_path.exists() and log_path.stat().st_size > 0 and not resume:
        raise FileExistsError(f"{out} already holds {EPISODES_FILE}; pass --resume to continue it or use another --out")
    name = policy_name or default_name(policy_ref)
    driver = RealRobotDriver.from_config(robot_config)
    driver.require_ready("run `eval --robot`")  # the API's one line of what is missing, before anything is written
    transport = driver.transport
    if not hasattr(transport, "episode_hint"):
        driver.close()
        raise HardwareNotConfigured(f"{robot_config}: transport.kind {driver.config.transport.kind!r} cannot serve scenario "
                                    "episodes; networked evaluation needs the zmq transport against `msarnn serve-twin`")
    # the server must serve this scenario: checked at hello, before the first command (robot_hal.zmq_transport)
    transport.expect = {"task": scn.task, "scenario": scn.name, "scenario_fingerprint": scenario_fingerprint(scn)}
    study = {"path": str(scn.path), "fingerprint": study_fingerprint(Sweep(path=scn.path, name="", description="",
                                                                             scenarios=(scn,), policies=()))}
    policy_fp = policy_fingerprint(policy_ref)
    specs = {i: scn.episode(i) for i in range(scn.episodes)}
    fps = {i: {"policy": policy_fp, "episode": episode_fingerprint(s), "study": study["fingerprint"]} for i, s in specs.items()}
    out.mkdir(parents=True, exist_ok=True)
    done: set[int] = set()
    if log_path.exists():
        repair_cut_line(log_path, note=lambda line: print(line, file=sys.stderr, flush=True))
        records = load_episodes(out)
        check_resume(out, records, study, {(scn.task, name): policy_fp}, {name},
                     {(scn.task, scn.name, name, i): f["episode"] for i, f in fps.items()})
        done = {r["episode"] for r in records if r["policy"] == name}
    if policy_ref == EXPERT:
        policy = PrivilegedExpert(driver)
    else:
        policy = load_policy(policy_ref)
        if getattr(policy, "task", None) not in (None, scn.task):
            raise ValueError(f"checkpoint {policy_ref} was trained on task {policy.task!r}; scenario {scn.path} is {scn.task!r}")
    atomic_write_text(out / "remote.json", json.dumps({"robot_config": str(Path(robot_config).resolve()),
                                                 "scenario": str(Path(scenario_path).resolve()), "policy": policy_ref},
                                                indent=2))
    try:
        transport.connect()  # hello: the server's announcement checked against `expect`, before any command or file
        with open_log(log_path) as log_file:
            for i in range(scn.episodes):
                if i in done:
                    continue
                spec = specs[i]
                transport.episode_hint = i
                before = {k: len(v) for k, v in transport.stats.items() if isinstance(v, list)}
                t0 = time.perf_counter()
                ep_log = run_episode(driver, policy, spec.horizon, realtime=True)
                twin = transport.twin or {}
                _check_twin(twin, scn, i, robot_config, fps[i]["episode"])
                stats = transport.stats
                link = {"transport": driver.config.transport.kind, "address": driver.config.transport.address,
                        "images": driver.config.transport.images,
                        "observe_rtt": _summary(stats["observe_rtt_s"][before["observe_rtt_s"]:]),
                        "ack": _summary(stats["ack_s"][before["ack_s"]:]),
                        "overruns": ep_log.n_overruns, "stale_obs": stats["stale_obs"],
                        "stale_replies": stats["stale_replies"], "timeouts": stats["timeouts"]}
                rec = episode_record(spec, policy_ref, name, twin["stages"], list(twin["stages"].values())[-1], ep_log,
                                     float(twin["tcp_distance_m"]), time.perf_counter() - t0)
                rec["link"] = link
                rec["fingerprints"] = fps[i]
                append_record(log_file, rec)
                if not quiet:
                    print(f"episode {i}: {'ok' if rec['success'] else 'fail'} {rec['stages']}  observe p50 "
                          f"{link['observe_rtt'].get('p50_ms')} ms, {ep_log.n_overruns} overruns", flush=True)
    finally:
        driver.close()
    return write_report(out, title=f"Networked eval {scn.task}/{scn.name} via {robot_config}")


def _check_twin(twin: dict, scn, i: int, robot_config, episode_fp: str) -> None:
    if not twin.get("twin_only") or "stages" not in twin:
        raise HardwareFault(f"the robot at {robot_config} reports no twin-only task stages: networked evaluation "
                            "scores episodes on a twin server (`msarnn serve-twin`)")
    if twin.get("scenario") != scn.name or twin.get("episode") != i:
        raise ScenarioError(scn.path, None, f"the twin server served scenario {twin.get('scenario')!r} episode "
                                            f"{twin.get('episode')}, this eval expects {scn.name!r} episode {i}: "
                                            f"start serve-twin with the same --scenario")
    if twin.get("episode_fingerprint") not in (None, episode_fp):
        raise ScenarioError(scn.path, None, f"the twin server's episode {i} is {twin['episode_fingerprint']}, this eval's "
                                            f"{episode_fp} (another scenario file of the same name?): start serve-twin "
                                            f"with the same --scenario")

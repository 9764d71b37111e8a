"""The twin as the robot: a scenario's episodes behind robot_hal.zmq_server, one episode per reset.

    backend = TwinEpisodes(load_scenario("scenarios/take_kettle/nominal.toml"))
    RobotServer(backend, bind="tcp://127.0.0.1:5555").serve()      # what `msarnn serve-twin` runs

Each `reset` builds the World of the next scenario episode (or the one a client asks for with
`select_episode`) exactly as in-process evaluation does (studies.rollout: same seed, task settings and
visual conditions) and puts the robot at the task's start pose when no home is given. Each
`command` is one control period of the twin followed by the task's stage checks, as in
sim.episode.run_task_episode.

Twin-only extras, which a real robot does not have and the protocol marks as such (`twin` fields):
`twin_state()` — episode index, task stages, TCP path length; `privileged_target()` — the task's
scripted expert, which reads privileged simulator state, stepped once per call on the latest
observation (so `msarnn eval --robot ... --policy expert` can run the expert on the policy
computer's side of the link).
"""
from __future__ import annotations

import numpy as np

from robot_hal.interface import CONTROL_RATE_HZ, CommandResult, Observation, RobotInterface
from robot_hal.urdf_spec import load_robot_spec
from studies.scenario import Scenario



class TwinEpisodes(RobotInterface):
    """A RobotInterface over a scenario's episodes (module docstring). Not thread-safe: one server."""

    def __init__(self, scenario: Scenario, render: bool = True) -> None:
        self.scenario = scenario
        self.render = bool(render)
        self.spec = load_robot_spec()
        self.control_period = 1.0 / CONTROL_RATE_HZ
        self.world = None
        self.episode_spec = None
        self._next = 0
        self._expert = None
        self._obs: Observation | None = None
        self._tcp_path = 0.0
        self._last_tcp = None
        self._steps = 0

    def select_episode(self, i: int) -> None:
        if not 0 <= i < self.scenario.episodes:
            raise ValueError(f"episode {i} not in this scenario's 0..{self.scenario.episodes - 1}")
        self._next = i

    # ------------------------------------------------------------------ RobotInterface
    def reset(self, home: np.ndarray | None = None) -> Observation:
        from sim.tasks import TaskConfig
        from sim.world import World, WorldConfig

        self.close()
        spec = self.episode_spec = self.scenario.episode(self._next % self.scenario.episodes)
        self._next += 1
        self.world = World(WorldConfig(task=spec.task, seed=spec.seed, task_config=TaskConfig(**spec.task_config_kwargs()),
                                       visual=spec, render=self.render))
        self.world.task.flags[:] = False
        self.world.robot.reset(self.world.task.start_pose() if home is None else home)
        self._expert = None
        self._tcp_path, self._last_tcp, self._steps = 0.0, None, 0
        return self.observe()

    def observe(self) -> Observation:
        self._obs = self.world.robot.observe()
        return self._obs

    def command(self, target: np.ndarray | None) -> CommandResult:
        res = self.world.robot.command(target)
        self.world.task.update()
        self._steps += 1
        pos = np.asarray(self.world.robot.link_pose("r_tcp")[0])
        if self._last_tcp is not None:
            self._tcp_path += float(np.linalg.norm(pos - self._last_tcp))
        self._last_tcp = pos
        return res

    def hold(self) -> None:
        self.world.robot.hold()

    def close(self) -> None:
        if self.world is not None:
            self.world.close()
            self.world = None

    # ------------------------------------------------------------------ twin-only extras
    def twin_info(self) -> dict:
        from studies.provenance import scenario_fingerprint

        s = self.scenario
        return {"twin_only": True, "task": s.task, "scenario": s.name, "scenario_fingerprint": scenario_fingerprint(s),
                "episodes": s.episodes, "render": self.render}

    def twin_state(self) -> dict:
        task = self.world.task
        from studies.provenance import episode_fingerprint

        if getattr(self, "_episode_fp", (None,))[0] is not self.episode_spec:
            self._episode_fp = (self.episode_spec, episode_fingerprint(self.episode_spec))
        return {"twin_only": True, "episode": self.episode_spec.episode, "scenario": self.episode_spec.scenario,
                "episode_fingerprint": self._episode_fp[1],
                "stages": {n: bool(f) for n, f in zip(task.stage_names, task.stages_reached())},
                "tcp_distance_m": self._tcp_path, "steps": self._steps}

    def privileged_target(self) -> np.ndarray:
        if self._expert is None:
            self._expert = self.world.task.make_expert()
            self._expert.reset()
        return np.asarray(self._expert.step(self._obs).target, dtype=np.float64)

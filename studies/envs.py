"""Gymnasium environments for the four tasks of the twin, registered when this module is imported.

    import gymnasium as gym
    import studies.envs  # registers msarnn/PlaceCoffee-v0, msarnn/OpenMicrowave-v0, msarnn/TakeKettle-v0,
                     # msarnn/RetrieveClothing-v0
    env = gym.make("msarnn/TakeKettle-v0", scenario="low_light", render_mode="rgb_array")
    obs, info = env.reset(seed=0)          # obs["left"], obs["right"]: (H, W, 3) uint8; obs["motor"]: (13,)
    obs, reward, terminated, truncated, info = env.step(obs["motor"])   # hold still for one period
    info["stages"]                         # {"grasp": False, "lift": False}
    frame = env.render()                   # (H, 2W, 3) uint8: left | right

Episode. `scenario` is a scenario file (a path) or the name of one in `scenarios/<task>/` ("nominal",
"low_light", ...; default "nominal"); its task must be the environment's. `reset(seed=s)` seeds the
environment's generator, which draws the scenario episode index i (0 <= i < 2**31 - 1); every
random thing in the episode (object poses, start, lighting, distractors, camera noise) is the
scenario's pure function of i (`studies.scenario.Scenario.episode`), so the same seed gives the same
episode, bit for bit. `reset(options={"episode": i})` runs exactly episode i of the scenario, the
one `msarnn sweep` runs as episode i. An episode is `horizon` control steps at 10 Hz (the scenario's,
150 by default); then `truncated` is True. `terminated` is True only with `terminate_on_success`
once the final stage holds (the runner, like the paper, judges the stages after the last step).

Spaces (D = 13, the motor layout of robot_hal.interface):
    observation  Dict(left: Box(0, 255, (H, W, 3), uint8), right: the same,
                      motor: Box((13,), float64))    H×W = the camera size in the URDF (RobotSpec)
    action       Box((13,), float64): the next motor target, bounded by the URDF joint ranges
                 (the observed motor's bounds are 5 % wider: measured joints overshoot slightly)
The base part of motor (x, y, yaw at indices 9..11) is in the odometry frame — relative to the
base pose at the episode's first step, as a policy sees it (`msarnn.data.to_start_frame`) — and
so is the base part of the action, which is mapped back to the world before it is sent. With
`base_frame="world"` both are the world frame the robot reports. The action goes through the one
safety layer and servo every policy goes through (robot_hal.safety -> ruckig -> twin): a target
outside a joint's range or too far from the last one is clipped, and `info` says so.

Reward: the change in the number of stages that hold (so an episode's return is the number of
stages that hold at its end). `info`: stages {name: bool}, is_success (the final stage holds),
episode, seed (the world seed), step, applied (13,) (the target sent, in the action's frame),
clipped (13,) bool, refused, reasons (the safety layer's messages).

The episode logic is not copied here: reset and step are `sim.episode.TaskSteps`, the task part
of the loop `msarnn eval` and `msarnn sweep` run, and the world is `sim.episode.scenario_world`, the
one the runner builds for the same scenario episode (tests/sim/test_envs.py drives the expert
through this environment and gets the runner's trajectory exactly).
"""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from robot_hal.interface import BASE_POSE as BASE, CONTROL_RATE_HZ, MOTOR_DOF
from robot_hal.odometry import from_start_frame, to_start_frame
from robot_hal.urdf_spec import load_robot_spec
from studies.scenario import Scenario, ScenarioError, load_scenario
from sim.tasks import TASK_NAMES

SCENARIO_DIR = Path(__file__).resolve().parents[1] / "scenarios"
BASE_FRAMES = ("start", "world")
MAX_EPISODE_INDEX = 2**31 - 1
OBS_MARGIN = 0.05  # observed motor bounds: each joint's range widened by 5 % of its width
#: environment id -> task name
ENV_IDS = {
    "msarnn/PlaceCoffee-v0": "place_coffee",
    "msarnn/OpenMicrowave-v0": "open_microwave",
    "msarnn/TakeKettle-v0": "take_kettle",
    "msarnn/RetrieveClothing-v0": "retrieve_clothing",
}


def resolve_scenario(task: str, scenario: str | Path | Scenario | None) -> Scenario:
    """A scenario path, a name in scenarios/<task>/ or a loaded Scenario -> the Scenario (of `task`)."""
    if isinstance(scenario, Scenario):
        scn = scenario
    else:
        ref = "nominal" if scenario is None else str(scenario)
        path = Path(ref)
        if path.suffix != ".toml" and not path.exists():
            path = SCENARIO_DIR / task / f"{ref}.toml"
            if not path.exists():
                names = sorted(p.stem for p in (SCENARIO_DIR / task).glob("*.toml"))
                raise ScenarioError(ref, None, f"no scenario named {ref!r} for task {task!r}; "
                                               f"allowed: a .toml path or one of {names}")
        scn = load_scenario(path)
    if scn.task != task:
        raise ScenarioError(scn.path, "task", f"is {scn.task!r}; this environment's task is {task!r}")
    return scn


def _motor_bounds(margin: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """URDF joint ranges, each widened by `margin` × its width; the base x, y, yaw widened to cover
    any pose relative to any other."""
    spec = load_robot_spec()
    low = np.array([j.lower for j in spec.joints], dtype=np.float64)
    high = np.array([j.upper for j in spec.joints], dtype=np.float64)
    span = high[BASE] - low[BASE]
    low[BASE], high[BASE] = -span, span
    pad = margin * (high - low)
    return low - pad, high + pad


class TaskEnv(gym.Env):
    """One task of the twin as a Gymnasium environment. See the module docstring for the contract."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": CONTROL_RATE_HZ}  # the twin's control rate

    def __init__(self, task: str, scenario: str | Path | Scenario | None = None, render_mode: str | None = None,
                 horizon: int | None = None, base_frame: str = "start", render_images: bool = True,
                 terminate_on_success: bool = False) -> None:
        if task not in TASK_NAMES:
            raise ValueError(f"task={task!r}: allowed {list(TASK_NAMES)}")
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode={render_mode!r}: allowed None or {self.metadata['render_modes']}")
        if base_frame not in BASE_FRAMES:
            raise ValueError(f"base_frame={base_frame!r}: allowed {list(BASE_FRAMES)}")
        if horizon is not None and (not isinstance(horizon, int) or horizon < 1):
            raise ValueError(f"horizon={horizon!r}: allowed an integer >= 1 (or None: the scenario's)")
        self.task = task
        self.scenario = resolve_scenario(task, scenario)
        self._episodes = replace(self.scenario, episodes=MAX_EPISODE_INDEX)
        self.horizon = int(horizon or self.scenario.horizon)
        self.render_mode = render_mode
        self.base_frame = base_frame
        self.render_images = bool(render_images)
        self.terminate_on_success = bool(terminate_on_success)
        spec = load_robot_spec()
        h, w = spec.camera_height, spec.camera_width  # the camera size, from the URDF
        image = spaces.Box(0, 255, shape=(h, w, 3), dtype=np.uint8)
        # measured joints overshoot their URDF range slightly (PyBullet's limits are soft: fingers
        # squeezing a handle read -0.3 mm); targets are clipped into the range by the safety layer
        self.observation_space = spaces.Dict({"left": image, "right": image,
                                              "motor": spaces.Box(*_motor_bounds(OBS_MARGIN), dtype=np.float64)})
        self.action_space = spaces.Box(*_motor_bounds(), dtype=np.float64)
        self.world = None
        self.spec_episode = None     # the studies.scenario.EpisodeSpec of the running episode
        self.observation = None      # the last robot_hal Observation (world frame), for runner policies
        self._steps = None
        self._origin = np.zeros(3)
        self._t = 0
        self._flags = np.zeros(0, dtype=bool)

    # ----------------------------------------------------------------------------------- frames
    def _to_obs_frame(self, motor: np.ndarray) -> np.ndarray:
        if self.base_frame == "world":
            return np.array(motor, dtype=np.float64)
        return to_start_frame(motor, self._origin)

    def _to_world(self, target: np.ndarray) -> np.ndarray:
        if self.base_frame == "world":
            return target
        return from_start_frame(target, self._origin)

    def _obs(self) -> dict[str, np.ndarray]:
        o = self.observation
        return {"left": np.array(o.left, dtype=np.uint8), "right": np.array(o.right, dtype=np.uint8),
                "motor": self._to_obs_frame(o.motor)}

    def _info(self, res=None) -> dict[str, Any]:
        names = self.world.task.stage_names
        info = {"stages": {n: bool(f) for n, f in zip(names, self._flags)}, "is_success": bool(self._flags[-1]),
                "episode": self.spec_episode.episode, "seed": self.spec_episode.seed, "step": self._t}
        if res is not None:
            info.update(applied=self._to_obs_frame(res.applied), clipped=np.array(res.clipped, dtype=bool),
                        refused=bool(res.refused), reasons=list(res.reasons))
        return info

    # -------------------------------------------------------------------------------------- API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        from sim.episode import TaskSteps, scenario_world

        options = dict(options or {})
        unknown = sorted(set(options) - {"episode"})
        if unknown:
            raise ValueError(f"reset(options=...): unknown key(s) {unknown}; allowed ['episode']")
        if "episode" in options:
            i = options["episode"]
            if not isinstance(i, (int, np.integer)) or not 0 <= i < MAX_EPISODE_INDEX:
                raise ValueError(f"reset(options={{'episode': {i!r}}}): allowed an integer 0..{MAX_EPISODE_INDEX - 1}")
        else:
            i = int(self.np_random.integers(0, MAX_EPISODE_INDEX))
        self._close_world()
        self.spec_episode = replace(self._episodes.episode(int(i)), horizon=self.horizon)
        self.world = scenario_world(self.spec_episode, render=self.render_images)
        self._steps = TaskSteps(self.world)
        self.observation = self._steps.reset()
        self._origin = np.array(self.observation.motor[BASE], dtype=np.float64)
        self._t = 0
        self._flags = np.zeros(len(self.world.task.stage_names), dtype=bool)
        return self._obs(), self._info()

    def step(self, action):
        if self._steps is None:
            raise RuntimeError("call reset() before step()")
        target = np.asarray(action, dtype=np.float64)
        if target.shape != (MOTOR_DOF,):
            raise ValueError(f"action has shape {target.shape}; allowed ({MOTOR_DOF},) (the motor layout of robot_hal.interface)")
        before = int(self._flags.sum())
        self.observation, res, self._flags = self._steps.step(self._to_world(target))
        self._t += 1
        reward = float(int(self._flags.sum()) - before)
        terminated = bool(self.terminate_on_success and self._flags[-1])
        truncated = self._t >= self.horizon
        return self._obs(), reward, terminated, truncated, self._info(res)

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        if self.observation is None:
            raise RuntimeError("call reset() before render()")
        return np.concatenate([self.observation.left, self.observation.right], axis=1)

    def _close_world(self) -> None:
        if self.world is not None:
            self.world.close()
        self.world, self._steps = None, None

    def close(self) -> None:
        self._close_world()


def _register() -> None:
    for env_id, task in ENV_IDS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point="studies.envs:TaskEnv", kwargs={"task": task})


_register()

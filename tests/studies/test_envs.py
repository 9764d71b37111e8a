"""The Gymnasium environments: Gymnasium's own contract checker over every task, the runner's
trajectory reproduced exactly through the environment, seeding, the odometry frame and safety."""
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import studies.envs
from sim.episode import run_task_episode, scenario_world
from studies.scenario import ScenarioError, load_scenario


@pytest.mark.parametrize("env_id", sorted(studies.envs.ENV_IDS))
def test_every_task_passes_gymnasiums_env_checker(env_id):
    env = gym.make(env_id, render_mode="rgb_array", horizon=4)
    assert env.unwrapped.task == studies.envs.ENV_IDS[env_id] and env.unwrapped.scenario.name == "nominal"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)  # raises on any contract violation
    # the only advice it may give: actions are physical targets [rad, m], not normalized to [-1, 1]
    assert all("normalized space" in str(w.message) for w in caught), [str(w.message) for w in caught]
    obs, info = env.reset(seed=1)
    frame = env.render()
    assert frame.shape == (128, 512, 3) and frame.dtype == np.uint8 and frame.std() > 1  # a rendered scene
    assert np.array_equal(frame[:, :256], obs["left"]) and np.array_equal(frame[:, 256:], obs["right"])
    assert set(info["stages"]) == set(env.unwrapped.world.task.stage_names) and not any(info["stages"].values())
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the passive checker of gym.make warns when obs leave the space
        for _ in range(4):
            obs, reward, terminated, truncated, info = env.step(obs["motor"])
    assert truncated and not terminated and obs in env.observation_space
    env.close()


def test_the_expert_through_the_environment_reproduces_the_runner_exactly():
    """Same scenario episode, same policy: the env's steps are the runner's steps, bit for bit."""
    scn = load_scenario(studies.envs.SCENARIO_DIR / "take_kettle" / "nominal.toml")
    spec = scn.episode(2)
    with scenario_world(spec, render=False) as world:
        ref = run_task_episode(world, world.task.make_expert(), spec.horizon)
    assert ref.success

    env = studies.envs.TaskEnv("take_kettle", scenario=scn.path, base_frame="world", render_images=False)
    obs, info = env.reset(options={"episode": 2})
    assert info["seed"] == spec.seed and info["episode"] == 2
    expert = env.world.task.make_expert()
    expert.reset()
    motors, returns, truncated = [], 0.0, False
    while not truncated:
        motors.append(obs["motor"])
        target = expert.step(env.observation).target
        obs, reward, _, truncated, info = env.step(target)
        returns += reward
    env.close()
    assert np.array_equal(np.stack(motors), ref.log.motor)
    assert info["stages"] == ref.stages() and info["is_success"]
    assert returns == sum(ref.stages().values())  # the return counts the stages that hold at the end


def test_odometry_frame_starts_at_zero_and_maps_actions_back_to_the_world():
    env = studies.envs.TaskEnv("place_coffee", render_images=False, horizon=3)
    obs, _ = env.reset(options={"episode": 0})  # a taught start 0.5 m behind the working pose
    world_motor = env.observation.motor
    assert world_motor[9] == pytest.approx(-0.5) and np.allclose(obs["motor"][9:12], 0.0)
    assert np.array_equal(obs["motor"][:9], world_motor[:9]) and obs["motor"][12] == world_motor[12]
    target = obs["motor"].copy()
    target[9] += 0.01  # 1 cm forward in the start frame = 1 cm along world x (start yaw 0)
    _, _, _, _, info = env.step(target)
    assert not info["clipped"].any() and np.allclose(info["applied"], target)
    assert env.world.robot._last_applied[9] == pytest.approx(world_motor[9] + 0.01)
    env.close()


def test_actions_pass_the_safety_layer():
    env = studies.envs.TaskEnv("take_kettle", render_images=False, horizon=3)
    obs, _ = env.reset(seed=0)
    target = obs["motor"].copy()
    target[0] += 2.0  # far beyond one period's reach of joint r_j1
    _, _, _, _, info = env.step(target)
    assert info["clipped"][0] and not info["clipped"][1:].any()
    assert info["applied"][0] < obs["motor"][0] + 2.0 and any("r_j1" in r for r in info["reasons"])
    with pytest.raises(ValueError, match=r"action has shape \(12,\); allowed \(13,\)"):
        env.step(target[:12])
    env.close()


def test_reset_seed_picks_the_episode_deterministically():
    env = studies.envs.TaskEnv("open_microwave", scenario="low_light")
    a, ia = env.reset(seed=7)
    b, ib = env.reset(seed=7)
    c, ic = env.reset(seed=8)
    env.close()
    assert ia["episode"] == ib["episode"] != ic["episode"]
    assert all(np.array_equal(a[k], b[k]) for k in a)
    assert not np.array_equal(a["left"], c["left"])  # another episode: other object poses / lighting


def test_bad_scenarios_are_named():
    with pytest.raises(ScenarioError, match=r"no scenario named 'lowlight' for task 'take_kettle'.*'low_light'"):
        gym.make("msarnn/TakeKettle-v0", scenario="lowlight")
    with pytest.raises(ScenarioError, match=r"nominal.toml: task: is 'place_coffee'; this environment's task is 'take_kettle'"):
        studies.envs.TaskEnv("take_kettle", scenario=studies.envs.SCENARIO_DIR / "place_coffee" / "nominal.toml")

"""The one contract between policies and robots: `RobotInterface`.

Every robot — the PyBullet twin (`robot_hal.pybullet_robot.PyBulletRobot`) and the hardware driver
(`robot_hal.real_driver.RealRobotDriver`) — implements this class, and one contract test suite
(`tests/robot_hal/test_contract.py`) runs over every implementation. A policy's control loop
(`robot_hal.loop`) talks to nothing else, so it runs unchanged on either.

Motor vector, D = 13, in this order everywhere in the project (units in brackets):

    index 0..6   arm joints j1..j7 of the right arm            [rad]
    index 7..8   gripper fingers (left, right), opening each   [m]
    index 9..10  base x, y in the odometry frame               [m]
    index 11     base yaw in the odometry frame                [rad]
    index 12     torso lift height                             [m]

The joint names, limits and velocity/acceleration/jerk limits come from the URDF via
`robot_hal.urdf_spec.load_robot_spec` (never typed twice).

Call order (one control period, 10 Hz by default):

    robot.reset(home)            # once per episode; returns the first Observation
    loop:
        obs = robot.observe()    # images + proprioception at obs.timestamp
        target = policy(obs)     # 13-D next target, np.float64 (D,)
        res = robot.command(target)   # safety -> ruckig servo -> actuators, for one control period
        # res.applied is what the robot was actually sent; res.refused / res.clipped say why not target
    robot.close()

`command(None)` means "no new target this period": the servo keeps following its last target and
its watchdog brings the robot to a stop after two missed periods. In the twin, simulated time
advances by exactly one control period per `command` call (synchronous); on hardware time runs by
itself and `command` returns without blocking on motion.
"""
from __future__ import annotations

import abc
from dataclasses import dataclass, field

import numpy as np

# The motor vector's parts, named once here; every other file uses these names, never literal indices.
ARM = slice(0, 7)              # arm joints j1..j7 [rad]
FINGERS = slice(7, 9)          # finger openings (left, right) [m]
BASE_POSE = slice(9, 12)       # base x [m], y [m], yaw [rad], in the odometry frame
BASE_X, BASE_Y, BASE_YAW = 9, 10, 11
LIFT = 12                      # torso lift height [m] (one DoF: an index)
ARM_AND_FINGERS = slice(0, 9)  # what Observation.arm_position / arm_velocity hold
BASE_AND_LIFT = slice(9, 13)   # what Observation.base / base_velocity hold
MOTOR_DOF = 13
# The control rate every backend runs at unless its config says otherwise (the paper's 10 Hz). What a
# robot actually runs at is `1 / robot.control_period`: datasets and checkpoints record that, and the
# loop refuses a policy trained at another rate (robot_hal.loop.check_control_rate).
CONTROL_RATE_HZ = 10.0


@dataclass(frozen=True)
class JointLimits:
    """Limits of one actuated degree of freedom, SI units (rad or m, per s, s², s³)."""

    name: str
    lower: float
    upper: float
    max_velocity: float
    max_acceleration: float
    max_jerk: float
    max_effort: float


@dataclass(frozen=True)
class RobotSpec:
    """The 13 actuated DoF in motor-vector order, plus camera facts (each eye's image size in pixels,
    the stereo baseline in m). Built from the URDF (robot_hal.urdf_spec.load_robot_spec)."""

    joints: tuple[JointLimits, ...]
    camera_width: int
    camera_height: int
    stereo_baseline: float

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    @property
    def lower(self) -> np.ndarray:
        return np.array([j.lower for j in self.joints], dtype=np.float64)

    @property
    def upper(self) -> np.ndarray:
        return np.array([j.upper for j in self.joints], dtype=np.float64)

    @property
    def max_velocity(self) -> np.ndarray:
        return np.array([j.max_velocity for j in self.joints], dtype=np.float64)

    @property
    def max_acceleration(self) -> np.ndarray:
        return np.array([j.max_acceleration for j in self.joints], dtype=np.float64)

    @property
    def max_jerk(self) -> np.ndarray:
        return np.array([j.max_jerk for j in self.joints], dtype=np.float64)


@dataclass
class Observation:
    """What the robot saw and felt at `timestamp`.

    left, right:      (H, W, 3) uint8 RGB images, H×W = the robot's camera size (RobotSpec, from the URDF);
                      rows top to bottom.
    arm_position:     (9,) float64 — arm joints [rad] and finger openings [m], motor order ARM_AND_FINGERS.
    arm_velocity:     (9,) float64 — their rates [rad/s, m/s].
    base:             (4,) float64 — base x [m], y [m], yaw [rad], torso lift [m], motor order BASE_AND_LIFT.
    base_velocity:    (4,) float64 — their rates.
    timestamp:        seconds since reset (simulated time in the twin, monotonic clock on hardware).
    Arrays are owned by the observation (never views into backend buffers).
    """

    left: np.ndarray
    right: np.ndarray
    arm_position: np.ndarray
    arm_velocity: np.ndarray
    base: np.ndarray
    base_velocity: np.ndarray
    timestamp: float

    @property
    def motor(self) -> np.ndarray:
        """(13,) float64: the motor vector R_t = [arm_position, base]."""
        return np.concatenate([self.arm_position, self.base])

    @classmethod
    def from_motor(cls, left: np.ndarray, right: np.ndarray, motor: np.ndarray, velocity: np.ndarray | None = None,
                   timestamp: float = 0.0) -> "Observation":
        """An observation from (13,) motor positions (and velocities; zero when None), split as the
        fields above; the arrays are copies."""
        motor = np.asarray(motor, dtype=np.float64)
        vel = np.zeros(MOTOR_DOF) if velocity is None else np.asarray(velocity, dtype=np.float64)
        return cls(left=left, right=right, arm_position=motor[ARM_AND_FINGERS].copy(),
                   arm_velocity=vel[ARM_AND_FINGERS].copy(), base=motor[BASE_AND_LIFT].copy(),
                   base_velocity=vel[BASE_AND_LIFT].copy(), timestamp=float(timestamp))


@dataclass
class CommandResult:
    """What `RobotInterface.command` actually did with a requested target.

    requested: (13,) the target as given (None when no target was given this period).
    applied:   (13,) the target handed to the servo after safety (the last applied target when refused).
    refused:   True when the target was rejected outright (non-finite values); the robot holds.
    clipped:   (13,) bool — DoF whose value was changed by joint-limit or step-limit clipping.
    reasons:   human-readable notes, one per refusal/clip, naming the DoF.
    """

    requested: np.ndarray | None
    applied: np.ndarray
    refused: bool = False
    clipped: np.ndarray = field(default_factory=lambda: np.zeros(MOTOR_DOF, dtype=bool))
    reasons: list[str] = field(default_factory=list)


class RobotInterface(abc.ABC):
    """Abstract robot. See the module docstring for units, shapes and call order."""

    spec: RobotSpec
    control_period: float  # seconds between targets (0.1 at 10 Hz)

    @abc.abstractmethod
    def reset(self, home: np.ndarray | None = None) -> Observation:
        """Move to `home` (13,) (the spec's home pose when None), clear the servo, return the first observation."""

    @abc.abstractmethod
    def observe(self) -> Observation:
        """Return the current observation. Does not advance time."""

    @abc.abstractmethod
    def command(self, target: np.ndarray | None) -> CommandResult:
        """Send the next 13-D target (or None for none this period); returns what was applied."""

    @abc.abstractmethod
    def close(self) -> None:
        """Release the backend (disconnect the client, stop the hardware stream). Idempotent."""

    def __enter__(self) -> "RobotInterface":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

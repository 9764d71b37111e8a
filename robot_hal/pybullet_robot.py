"""The PyBullet digital twin of the mobile manipulator, behind `RobotInterface`.

    robot = PyBulletRobot()                      # own DIRECT client: gravity, 1/240 s step, a floor
    robot = PyBulletRobot(client=world.client)   # attach to a world's client (it owns the floor)
    obs = robot.reset()                          # HOME_POSE, servo at rest, sim_time 0
    res = robot.command(target)                  # safety -> ruckig servo -> 24 physics substeps
    robot.close()                                # disconnects only a client it created

Per `command` (one control period, 0.1 s at 10 Hz): `apply_safety(target, last applied, limits)`;
unless the target was None, `servo.set_target(res.applied)` (a refused target re-sends the last
applied one, so the robot holds there, as on hardware); then `servo.ticks_per_period`
times: `sp = servo.step()` -> POSITION_CONTROL of the 13 joints (target position sp.position,
target velocity sp.velocity, force = the joint's URDF effort limit) -> `stepSimulation()` -> every
callable in `step_hooks`. Simulated time advances by exactly one control period.

The base is driven through the virtual joints base_x, base_y, base_yaw of the fixed root link
`odom`, which coincides with the world frame: base (x, y, yaw) are odometry = world coordinates.

Cameras: both eyes render from the URDF optical frames `cam_left_optical` / `cam_right_optical`
(z forward, x right, y down), pinhole, horizontal field of view CAMERA_HFOV_DEG (ZED-like), clip
planes CAMERA_NEAR..CAMERA_FAR m. Images are (H, W, 3) uint8 RGB, rows top to bottom, H×W =
`image_size` (default: the camera size in the URDF, `spec.camera_height` × `spec.camera_width`). With `render=False` nothing is rendered and both images are
zeros of that shape (fast physics-only rollouts). Lighting and pixel noise come from
`RenderSettings`; every lighting argument is passed on every getCameraImage call (TinyRenderer
keeps them between calls otherwise). The EGL renderer ignores light colour, the ambient/diffuse/
specular coefficients and shadows (a PyBullet limitation): lighting studies need 'tiny'. EGL draws
only bodies loaded after its plugin: choose it at construction (`render_settings=`); an attaching
robot's owner calls `load_egl_renderer(client)` before loading any body. Noise is drawn only from
the generator given to `set_render_settings`.

Every PyBullet call goes through this robot's own client object (never the global client), so many
robots run in parallel processes. Same commands on fresh instances give bit-identical observations.
"""
from __future__ import annotations

import importlib.util
import math
import typing
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Callable

import numpy as np

from dataio import typed_toml
from robot_hal.bullet import bullet_client, connect, pybullet  # PyBullet without its start-up lines
from robot_hal.interface import CONTROL_RATE_HZ, MOTOR_DOF, CommandResult, Observation, RobotInterface
from robot_hal.safety import apply_safety, limits_from_spec
from robot_hal.servo import RuckigServo, Setpoint
from robot_hal.urdf_spec import CAMERA_LINKS, DEFAULT_URDF, HOME_POSE, MOTOR_NAMES, load_robot_spec

CAMERA_HFOV_DEG = 90.0  # ZED (1st gen) horizontal field of view; vertical follows from the aspect ratio
CAMERA_NEAR, CAMERA_FAR = 0.02, 5.0  # m
FINGER_LINKS = ("r_finger_l_link", "r_finger_r_link")
PAD_FRICTION = 1.2  # lateral friction of the finger links (rubber pads)
# POSITION_CONTROL gains (PyBullet's motor: desired rate = kp·(q*-q)/dt + kd·(v*-v) + v); the
# ruckig setpoints carry a feed-forward velocity, so modest kp tracks closely without ringing.
POSITION_GAIN, VELOCITY_GAIN = 0.3, 1.0


@dataclass(frozen=True)
class RenderSettings:
    """Lighting and pixel noise of both eyes.

    renderer:        'tiny' (TinyRenderer, CPU, honours all lighting) or 'egl' (EGL plugin; lighting
                     direction only)
    light_direction: (3,) direction towards the light in the world frame (normalised by PyBullet)
    light_color:     (3,) RGB in [0, 1]
    light_distance:  m, distance of the light for the shadow map
    ambient, diffuse, specular: lighting coefficients (>= 0)
    shadow:          cast shadows (TinyRenderer; ~40% slower)
    noise_std:       standard deviation of additive Gaussian pixel noise, uint8 units (0: none)
    """

    renderer: str = field(default="tiny", metadata={"choices": ("tiny", "egl")})
    light_direction: tuple[float, float, float] = (0.4, 0.3, 1.0)
    light_color: tuple[float, float, float] = field(default=(1.0, 1.0, 1.0), metadata={"ge": 0.0, "le": 1.0})
    light_distance: float = field(default=3.0, metadata={"gt": 0.0})
    ambient: float = field(default=0.6, metadata={"ge": 0.0})
    diffuse: float = field(default=0.35, metadata={"ge": 0.0})
    specular: float = field(default=0.05, metadata={"ge": 0.0})
    shadow: bool = False
    noise_std: float = field(default=0.0, metadata={"ge": 0.0})

    def __post_init__(self) -> None:
        """Every field parsed by its type hint and checked against its metadata (dataio.typed_toml)."""
        object.__setattr__(self, "shadow", bool(self.shadow))
        hints = typing.get_type_hints(type(self))
        for f in fields(self):
            where = f"RenderSettings.{f.name}"
            value = typed_toml.coerce(getattr(self, f.name), hints[f.name], where, ValueError)
            typed_toml.check_range(value, f.metadata, where, ValueError)
            object.__setattr__(self, f.name, value)
        if not any(self.light_direction):
            raise ValueError("RenderSettings.light_direction must not be the zero vector")

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str = "<dict>") -> "RenderSettings":
        """Build from a TOML table; an unknown key or a bad value raises ValueError naming `source` and the key."""
        typed_toml.check_keys(data, [f.name for f in fields(cls)], source, ValueError, what="render settings")
        try:
            return cls(**data)
        except ValueError as e:
            raise ValueError(f"{source}: {e}") from None


def load_egl_renderer(client: bullet_client.BulletClient) -> int:
    """Load PyBullet's EGL renderer plugin into `client`; call it before loading any body (it draws only
    bodies loaded after it). Returns the plugin id. Raises RuntimeError when the plugin is unavailable."""
    found = importlib.util.find_spec("eglRenderer")
    plugin = client.loadPlugin(found.origin, "_eglRendererPlugin") if found is not None and found.origin else -1
    if plugin < 0:
        raise RuntimeError("the EGL renderer plugin of PyBullet could not be loaded; use renderer='tiny'")
    return plugin


class PyBulletRobot(RobotInterface):
    """The twin. See the module docstring for the control period, frames, images and clients."""

    def __init__(
        self,
        *,
        urdf_path: str | Path = DEFAULT_URDF,
        client: bullet_client.BulletClient | None = None,
        gui: bool = False,
        control_rate_hz: float = CONTROL_RATE_HZ,
        servo_rate_hz: float = 240.0,
        render: bool = True,
        image_size: tuple[int, int] | None = None,
        render_settings: RenderSettings | None = None,
    ) -> None:
        if not (math.isfinite(control_rate_hz) and control_rate_hz > 0):
            raise ValueError(f"control_rate_hz must be > 0, got {control_rate_hz!r}")
        self.spec = load_robot_spec(urdf_path)
        h, w = (int(x) for x in (image_size or (self.spec.camera_height, self.spec.camera_width)))
        if h < 1 or w < 1:
            raise ValueError(f"image_size must be (H, W) with H, W >= 1, got {image_size!r}")
        self.image_size = (h, w)
        self.render = bool(render)
        self.control_period = 1.0 / float(control_rate_hz)
        self.servo = RuckigServo(self.spec, servo_rate_hz, self.control_period)
        self.servo_period = 1.0 / float(servo_rate_hz)
        self._limits = limits_from_spec(self.spec, self.control_period)
        settings = render_settings or RenderSettings()
        self._owns_client = client is None
        self._egl_plugin: int | None = None
        if client is None:
            client = connect(gui=gui)
            if settings.renderer == "egl" and self.render:
                self._egl_plugin = load_egl_renderer(client)  # before any body: it syncs bodies as they load
            client.setGravity(0, 0, -9.81)
            client.setTimeStep(self.servo_period)
            client.setPhysicsEngineParameter(deterministicOverlappingPairs=1)
            col = client.createCollisionShape(pybullet.GEOM_BOX, halfExtents=[10, 10, 0.01])
            vis = client.createVisualShape(pybullet.GEOM_BOX, halfExtents=[10, 10, 0.01], rgbaColor=[0.55, 0.55, 0.52, 1])
            self.floor_id = client.createMultiBody(0, col, vis, basePosition=[0, 0, -0.01])
        else:
            step = client.getPhysicsEngineParameters()["fixedTimeStep"]
            if abs(step - self.servo_period) > 1e-9:
                raise ValueError(f"the client's time step {step} s differs from 1/servo_rate_hz = {self.servo_period} s")
            self.floor_id = None
        self.client = client
        self._closed = False
        self.body_id = client.loadURDF(str(urdf_path), [0, 0, 0], [0, 0, 0, 1], useFixedBase=True,
                                       flags=pybullet.URDF_USE_INERTIA_FROM_FILE)
        self._links: dict[str, int] = {client.getBodyInfo(self.body_id)[0].decode(): -1}
        joints: dict[str, int] = {}
        for i in range(client.getNumJoints(self.body_id)):
            info = client.getJointInfo(self.body_id, i)
            joints[info[1].decode()] = i
            self._links[info[12].decode()] = i
        #: {motor joint name: PyBullet joint index}, motor order
        self.joint_indices = {name: joints[name] for name in MOTOR_NAMES}
        self._motor_idx = [self.joint_indices[n] for n in MOTOR_NAMES]
        self._forces = [j.max_effort for j in self.spec.joints]
        self._kp = [POSITION_GAIN] * MOTOR_DOF
        self._kd = [VELOCITY_GAIN] * MOTOR_DOF
        for name in FINGER_LINKS:
            client.changeDynamics(self.body_id, self._links[name], lateralFriction=PAD_FRICTION,
                                  spinningFriction=0.002, frictionAnchor=1)
        self._cam_links = (self._links["cam_left_optical"], self._links["cam_right_optical"])
        self._aspect = w / h
        vfov = math.degrees(2 * math.atan(math.tan(math.radians(CAMERA_HFOV_DEG) / 2) / self._aspect))
        self._projection = client.computeProjectionMatrixFOV(vfov, self._aspect, CAMERA_NEAR, CAMERA_FAR)
        self._render_settings = RenderSettings()
        self._noise_rng: np.random.Generator | None = None
        self.set_render_settings(settings, None)
        #: called after every physics substep (grasp anchors, moving distractors, visual updates)
        self.step_hooks: list[Callable[[], None]] = []
        self._ticks = 0
        self._last_applied = np.array(HOME_POSE)
        self._set_state(self._last_applied)
        self.servo.reset(self._last_applied)

    # ------------------------------------------------------------------ RobotInterface
    def reset(self, home: np.ndarray | None = None) -> Observation:
        """Teleport every DoF to `home` (13,) (HOME_POSE when None) at rest, reset the servo, sim_time 0."""
        self._check_open()
        q = np.array(HOME_POSE if home is None else home, dtype=np.float64)
        if q.shape != (MOTOR_DOF,) or not np.all(np.isfinite(q)):
            raise ValueError(f"home must be a finite ({MOTOR_DOF},) motor vector, got {q!r}")
        bad = np.flatnonzero((q < self.spec.lower) | (q > self.spec.upper))
        if bad.size:
            raise ValueError("home outside the joint limits at " + ", ".join(
                f"{self.spec.names[i]}={q[i]:.6g} not in [{self.spec.lower[i]:.6g}, {self.spec.upper[i]:.6g}]" for i in bad))
        self._set_state(q)
        self.servo.reset(q)
        self._last_applied = q.copy()
        self._ticks = 0
        return self.observe()

    def observe(self) -> Observation:
        self._check_open()
        states = self.client.getJointStates(self.body_id, self._motor_idx)
        pos = np.array([s[0] for s in states], dtype=np.float64)
        vel = np.array([s[1] for s in states], dtype=np.float64)
        left, right = self.render_stereo()
        return Observation.from_motor(left, right, pos, vel, timestamp=self.sim_time)

    def command(self, target: np.ndarray | None) -> CommandResult:
        self._check_open()
        res = apply_safety(target, self._last_applied, self._limits)
        if target is not None:  # a refused target re-sends the last applied one: the robot holds there
            self.servo.set_target(res.applied)
            self._last_applied = res.applied.copy()
        for _ in range(self.servo.ticks_per_period):
            self._send(self.servo.step())
            self.client.stepSimulation()
            self._ticks += 1
            for hook in self.step_hooks:
                hook()
        return res

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        if self._owns_client:
            try:
                self.client.disconnect()
            except pybullet.error:  # the server is already gone
                pass

    # ------------------------------------------------------------------ twin extras
    def hold(self) -> None:
        """Brake every DoF to rest now and hold (what the servo watchdog does after two missed periods);
        the robot server's watchdog calls it. The brake runs in the following `command` calls."""
        self._check_open()
        self.servo.stop()

    @property
    def sim_time(self) -> float:
        """Simulated seconds since the last reset (servo ticks × servo period)."""
        return self._ticks * self.servo_period

    def link_index(self, name: str) -> int:
        """PyBullet link index of URDF link `name` (-1 for the root `odom`)."""
        try:
            return self._links[name]
        except KeyError:
            raise KeyError(f"unknown link {name!r}; links: {sorted(self._links)}") from None

    def link_pose(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """World pose of URDF link frame `name`: position (3,) [m], quaternion (4,) xyzw."""
        self._check_open()
        idx = self.link_index(name)
        if idx < 0:
            pos, quat = self.client.getBasePositionAndOrientation(self.body_id)
        else:
            st = self.client.getLinkState(self.body_id, idx, computeForwardKinematics=True)
            pos, quat = st[4], st[5]
        return np.array(pos, dtype=np.float64), np.array(quat, dtype=np.float64)

    def finger_contacts(self, body_id: int) -> tuple[bool, bool]:
        """Whether the (left, right) finger currently touches body `body_id` (after the last substep)."""
        return tuple(  # type: ignore[return-value]
            len(self.client.getContactPoints(bodyA=self.body_id, bodyB=body_id, linkIndexA=self._links[n])) > 0
            for n in FINGER_LINKS
        )

    @property
    def render_settings(self) -> RenderSettings:
        return self._render_settings

    def set_render_settings(self, settings: RenderSettings, rng: np.random.Generator | None = None) -> None:
        """Use `settings` for every later image; pixel noise (noise_std > 0) is drawn from `rng` only."""
        if not isinstance(settings, RenderSettings):
            raise TypeError(f"settings must be a RenderSettings, got {type(settings).__name__}")
        if settings.noise_std > 0 and rng is None:
            raise ValueError("RenderSettings.noise_std > 0 needs an explicit np.random.Generator `rng`")
        if settings.renderer == "egl" and self._owns_client and self._egl_plugin is None and self.render:
            raise RuntimeError("renderer='egl' must be chosen when the robot is built (render_settings=...): "
                               "the EGL plugin only draws bodies loaded after it")
        self._render_settings = settings
        self._noise_rng = rng

    def render_stereo(self) -> tuple[np.ndarray, np.ndarray]:
        """(left, right) images (H, W, 3) uint8 from the current link poses; zeros when render=False."""
        h, w = self.image_size
        if not self.render:
            return np.zeros((h, w, 3), np.uint8), np.zeros((h, w, 3), np.uint8)
        s = self._render_settings
        renderer = pybullet.ER_BULLET_HARDWARE_OPENGL if s.renderer == "egl" else pybullet.ER_TINY_RENDERER
        images = []
        for view in self._camera_views():
            _, _, rgba, _, _ = self.client.getCameraImage(
                w, h, view, self._projection,
                lightDirection=s.light_direction, lightColor=s.light_color, lightDistance=s.light_distance,
                shadow=int(s.shadow), lightAmbientCoeff=s.ambient, lightDiffuseCoeff=s.diffuse,
                lightSpecularCoeff=s.specular, renderer=renderer, flags=pybullet.ER_NO_SEGMENTATION_MASK,
            )
            img = np.asarray(rgba, dtype=np.uint8).reshape(h, w, 4)[:, :, :3].copy()
            if s.noise_std > 0:
                noise = self._noise_rng.standard_normal(img.shape, dtype=np.float32) * np.float32(s.noise_std)
                img = np.clip(np.rint(img.astype(np.float32) + noise), 0, 255).astype(np.uint8)
            images.append(img)
        return images[0], images[1]

    def project(self, points: np.ndarray) -> np.ndarray:
        """World points (K, 3) [m] → their image positions (2, K, 2) in the (left, right) cameras, as
        (row, col) normalized like the attention points (0 top/left edge, 1 bottom/right edge; values
        outside [0, 1] are outside the frame; NaN behind the camera). Twin-only (privileged geometry)."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        hom = np.concatenate([pts, np.ones((len(pts), 1))], axis=1)
        proj = np.array(self._projection, dtype=np.float64).reshape(4, 4).T  # column-major → matrix
        out = np.full((2, len(pts), 2), np.nan)
        for e, view in enumerate(self._camera_views()):
            clip = hom @ (proj @ np.array(view, dtype=np.float64).reshape(4, 4).T).T   # (K, 4)
            ok = clip[:, 3] > 1e-9
            ndc = clip[ok, :2] / clip[ok, 3:4]
            out[e, ok, 0] = (1.0 - ndc[:, 1]) / 2.0
            out[e, ok, 1] = (ndc[:, 0] + 1.0) / 2.0
        return out

    def self_mask(self) -> np.ndarray:
        """(2, H, W) bool: the pixels of the (left, right) image in which the robot sees its own body (arm,
        gripper, base) at its current pose; rendered with PyBullet's segmentation, whatever the lighting.
        A zoom-out that stands in for a start further back must leave these where they are: the robot's
        body moves with its cameras (msarnn's synthesised approaches, `self_mask.npz` of a collection)."""
        self._check_open()
        if not self.render:
            raise RuntimeError("self_mask needs a rendering robot (render=True)")
        h, w = self.image_size
        masks = []
        for view in self._camera_views():
            _, _, _, _, seg = self.client.getCameraImage(w, h, view, self._projection, renderer=pybullet.ER_TINY_RENDERER)
            masks.append(np.asarray(seg).reshape(h, w) == self.body_id)
        return np.stack(masks)

    def drive_focus(self) -> np.ndarray:
        """(2, 2): for the (left, right) camera the (row, col) image position, normalized as `project`, that the
        scene expands from while the base drives straight ahead (shrinks towards when it backs off): where the
        base's horizontal heading projects, the horizon straight ahead. With the head camera pitched down it
        lies above the image (row < 0): backing off moves a scene towards the top of the frame, not towards
        its centre. The focus a training-time zoom-out should shrink about to show the scene as from further
        back (msarnn `[data] zoom_focus`, `scripts/drive_focus.py`). Twin-only (privileged geometry)."""
        _, quat = self.link_pose("base_link")
        heading = np.array(self.client.getMatrixFromQuaternion(quat)).reshape(3, 3)[:, 0]
        heading[2] = 0.0
        heading /= np.linalg.norm(heading)
        out = np.empty((2, 2))
        for e, name in enumerate(CAMERA_LINKS):
            eye, _ = self.link_pose(name)
            out[e] = self.project((eye + 1e6 * heading)[None])[e, 0]
        return out

    # ------------------------------------------------------------------ internals
    def _camera_views(self) -> list:
        """The (left, right) view matrices (PyBullet's 16-float column-major lists) at the current link poses."""
        views = []
        for idx in self._cam_links:
            st = self.client.getLinkState(self.body_id, idx, computeForwardKinematics=True)
            eye = np.array(st[4])
            rot = np.array(self.client.getMatrixFromQuaternion(st[5])).reshape(3, 3)
            views.append(self.client.computeViewMatrix(eye, eye + rot[:, 2], -rot[:, 1]))  # optical z forward, y down
        return views

    def _set_state(self, q: np.ndarray) -> None:
        for idx, value in zip(self._motor_idx, q):
            self.client.resetJointState(self.body_id, idx, float(value), 0.0)
        zeros = np.zeros(MOTOR_DOF)
        self._send(Setpoint(q, zeros, zeros))

    def _send(self, sp: Setpoint) -> None:
        self.client.setJointMotorControlArray(
            self.body_id, self._motor_idx, pybullet.POSITION_CONTROL,
            targetPositions=sp.position.tolist(), targetVelocities=sp.velocity.tolist(),
            forces=self._forces, positionGains=self._kp, velocityGains=self._kd,
        )

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError("PyBulletRobot is closed")

"""Put an episode's visual conditions into a PyBullet world: distractors, background board, lighting.

    handles = apply_visuals(client, spec, table_frame=world.table, rng=np.random.default_rng([seed, 1]))
    robot.set_render_settings(RenderSettings(**handles.render_settings_kwargs))
    after every physics substep:  handles.update(sim_time)    # moves the "moving" distractors
    handles.remove()                                           # optional: delete what was added

`spec` is a `studies.scenario.EpisodeSpec` (every value concrete). `client` is a BulletClient (never the
global client). `table_frame` is the table top: `.center` (x, y, z) of the top surface [m] in the
world, `.size` (x, y) [m] and `.yaw` [rad] (sim.tasks.TableFrame), or a tuple (cx, cy, cz, sx, sy,
yaw). Table frame: origin at the top-surface centre, +x away from the robot (the robot approaches
from -x), +y to its left; the floor is at world z = 0.

Distractors are visual-only multibodies (no collision shape: the robot and objects pass through
them, so they disturb only the images) standing on the table top; "moving" ones are kinematic and
oscillate along `heading`: p(t) = p0 + amplitude * sin(omega t + phase) * u, omega = speed /
amplitude, so `speed` is the peak speed [m/s]. A distractor whose path comes closer than
`clearance` (+ its half size + the circle's radius) to the target (`target_xy`) or to a `keep_out`
circle is re-placed uniformly in its region with `rng` (so the scene is a function of spec + rng);
`handles.distractor_positions` says where they went.

The background board is a vertical quad (visual only) standing on the floor `distance` m behind the
table's far edge, facing the robot, in a flat colour or a procedural texture (numpy, saved to a
temporary PNG for `loadTexture`, mapped once across the board).

Lighting becomes `render_settings_kwargs` for the robot's TinyRenderer (robot_hal.pybullet_robot.
RenderSettings(**kwargs)): light_direction (from the scene towards the light), light_color (the hue),
ambient, diffuse, specular coefficients, shadow, noise_std (the robot adds the pixel noise from its
own seeded generator). The nominal lighting gives exactly RenderSettings' defaults, so a nominal
scenario renders like the demonstrations (collected without a visual spec). TinyRenderer shades a
pixel as colour * (ambient + shadow * (diffuse * n.l + specular) * light_color), linear in the three
coefficients, so `intensity` scales all three and 0.5 halves the brightness of lit surfaces (the renderer's clear colour, where no geometry is, is
not lit: enclose the scene to make "half illumination" apply to every pixel). EGL ignores all of
this but the direction; lighting studies need TinyRenderer (`tiny_renderer_kwargs`).
"""
from __future__ import annotations

import math
import os
import tempfile
import warnings
from dataclasses import dataclass, field
from typing import Any, Sequence

import cv2
import numpy as np
import pybullet

#: TinyRenderer's own default coefficients: the nominal (intensity 1.0) lighting.
NOMINAL_AMBIENT = 0.6
NOMINAL_DIFFUSE = 0.35
NOMINAL_SPECULAR = 0.05
LIGHT_DISTANCE = 3.0    # m, for TinyRenderer's shadow map (robot_hal RenderSettings' default)
TEXTURE_SIZE = 256      # px, square procedural textures
_REPLACE_TRIES = 200


@dataclass(frozen=True)
class _Frame:
    cx: float
    cy: float
    cz: float
    sx: float
    sy: float
    yaw: float

    def to_world(self, x: float, y: float) -> tuple[float, float]:
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return self.cx + c * x - s * y, self.cy + s * x + c * y


def _frame(table_frame: Any) -> _Frame:
    if isinstance(table_frame, (tuple, list)):
        return _Frame(*map(float, table_frame))
    (cx, cy, cz), (sx, sy) = table_frame.center, table_frame.size
    return _Frame(float(cx), float(cy), float(cz), float(sx), float(sy), float(table_frame.yaw))


# -------------------------------------------------------------------------------------- lighting
def render_settings(lighting, noise_std: float = 0.0) -> dict[str, Any]:
    """The renderer settings of a `LightingSpec` (see the module docstring for the shading model)."""
    k = float(lighting.intensity)
    return {
        "light_direction": [float(v) for v in lighting.direction],
        "light_color": [float(v) for v in lighting.colour],
        "ambient": NOMINAL_AMBIENT * k,
        "diffuse": NOMINAL_DIFFUSE * k,
        "specular": NOMINAL_SPECULAR * k,
        "shadow": bool(lighting.shadows),
        "noise_std": float(noise_std),
    }


def tiny_renderer_kwargs(settings: dict[str, Any]) -> dict[str, Any]:
    """`render_settings` as keyword arguments of `getCameraImage` (pass all of them on every call:
    TinyRenderer's lighting arguments are sticky between calls)."""
    return {
        "renderer": pybullet.ER_TINY_RENDERER,
        "lightDirection": settings["light_direction"],
        "lightColor": settings["light_color"],
        "lightDistance": LIGHT_DISTANCE,
        "lightAmbientCoeff": settings["ambient"],
        "lightDiffuseCoeff": settings["diffuse"],
        "lightSpecularCoeff": settings["specular"],
        "shadow": int(settings["shadow"]),
    }


# ------------------------------------------------------------------------------------ textures
def make_texture(kind: str, colour: Sequence[float], colour2: Sequence[float], cells: int, seed: int,
                 size: int = TEXTURE_SIZE) -> np.ndarray:
    """(size, size, 3) uint8 RGB pattern: "checker" (cells × cells squares), "stripes" (cells
    vertical stripe pairs) or "noise" (cells × cells blocks mixing the two colours at random)."""
    a = np.asarray(colour, dtype=np.float64)
    b = np.asarray(colour2, dtype=np.float64)
    idx = np.arange(size) * cells // size  # cell index of each pixel row/column
    if kind == "checker":
        w = ((idx[:, None] + idx[None, :]) % 2).astype(np.float64)
    elif kind == "stripes":
        w = np.broadcast_to((idx[None, :] % 2).astype(np.float64), (size, size))
    elif kind == "noise":
        w = np.random.default_rng(seed).random((cells, cells))[idx[:, None], idx[None, :]]
    else:
        raise ValueError(f"texture kind {kind!r}: allowed 'checker', 'stripes', 'noise'")
    img = (1.0 - w)[..., None] * a + w[..., None] * b
    return np.clip(np.rint(img * 255.0), 0, 255).astype(np.uint8)


def _load_texture(client, rgb: np.ndarray) -> int:
    fd, tmp = tempfile.mkstemp(prefix="msarnn_texture_", suffix=".png")
    os.close(fd)
    try:
        if not cv2.imwrite(tmp, np.ascontiguousarray(rgb[..., ::-1])):
            raise RuntimeError(f"could not write texture {tmp}")
        tex = client.loadTexture(tmp)
    finally:
        os.unlink(tmp)
    if tex < 0:
        raise RuntimeError("pybullet loadTexture failed for a procedural background texture")
    return tex


# -------------------------------------------------------------------------------------- handles
@dataclass
class _Mover:
    body: int
    p0: np.ndarray        # (3,) world position at sin(...) = 0
    axis: np.ndarray      # (3,) world unit direction of travel
    amplitude: float
    omega: float
    phase: float
    orientation: tuple

    def position(self, t: float) -> np.ndarray:
        return self.p0 + self.amplitude * math.sin(self.omega * t + self.phase) * self.axis


@dataclass
class VisualHandles:
    """What `apply_visuals` added. `update(t)` (t: simulated seconds since reset) places the moving
    distractors; call it after every physics substep or control step."""

    client: Any
    render_settings_kwargs: dict[str, Any]
    distractor_ids: list[int] = field(default_factory=list)
    distractor_positions: list[tuple[float, float, float]] = field(default_factory=list)  # world, at t=0
    board_id: int | None = None
    texture_id: int | None = None
    movers: list[_Mover] = field(default_factory=list)

    def update(self, t: float) -> None:
        for m in self.movers:
            self.client.resetBasePositionAndOrientation(m.body, m.position(t).tolist(), m.orientation)

    def remove(self) -> None:
        for b in [*self.distractor_ids, *([self.board_id] if self.board_id is not None else [])]:
            self.client.removeBody(b)
        self.distractor_ids, self.movers, self.board_id = [], [], None


# ------------------------------------------------------------------------------------- building
def _seg_dist(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    ab = b - a
    t = 0.0 if not ab.any() else float(np.clip(np.dot(p - a, ab) / np.dot(ab, ab), 0.0, 1.0))
    return float(np.linalg.norm(p - (a + t * ab)))


def _margin(d, xy: np.ndarray, circles: list[tuple[float, float, float]]) -> float:
    """Smallest gap between the distractor's path (table frame) and every keep-out circle."""
    u = np.array([math.cos(d.heading), math.sin(d.heading)]) * (d.amplitude if d.motion == "moving" else 0.0)
    need = d.clearance + d.size / 2
    return min((_seg_dist(np.array(c[:2]), xy - u, xy + u) - c[2] - need for c in circles), default=math.inf)


def _place(d, origin: np.ndarray, circles, rng: np.random.Generator) -> np.ndarray:
    xy = origin + (d.x, d.y)
    if _margin(d, xy, circles) >= 0:
        return xy
    best, best_m = xy, _margin(d, xy, circles)
    for _ in range(_REPLACE_TRIES):
        cand = origin + (rng.uniform(*d.region_x), rng.uniform(*d.region_y))
        m = _margin(d, cand, circles)
        if m >= 0:
            return cand
        if m > best_m:
            best, best_m = cand, m
    warnings.warn(f"distractor {d.shape} ({d.size:.3f} m): no place in its region keeps the clearance; "
                  f"closest gap {best_m:.3f} m", RuntimeWarning, stacklevel=3)
    return best


def _visual_shape(client, shape: str, size: float, rgba: list[float]) -> int:
    if shape == "box":
        return client.createVisualShape(pybullet.GEOM_BOX, halfExtents=[size / 2] * 3, rgbaColor=rgba)
    if shape == "cylinder":
        return client.createVisualShape(pybullet.GEOM_CYLINDER, radius=size / 2, length=size, rgbaColor=rgba)
    if shape == "sphere":
        return client.createVisualShape(pybullet.GEOM_SPHERE, radius=size / 2, rgbaColor=rgba)
    raise ValueError(f"distractor shape {shape!r}: allowed 'box', 'cylinder', 'sphere'")


def _board_shape(client, width: float, height: float, rgba: list[float]) -> int:
    """A vertical quad in the body's y-z plane facing -x (the robot), UVs spanning the whole texture
    once (a GEOM_BOX maps only part of a texture onto each face)."""
    w, hh = width / 2, height / 2
    return client.createVisualShape(
        pybullet.GEOM_MESH, vertices=[[0, -w, -hh], [0, w, -hh], [0, w, hh], [0, -w, hh]],
        indices=[0, 2, 1, 0, 3, 2], uvs=[[0, 0], [1, 0], [1, 1], [0, 1]], normals=[[-1, 0, 0]] * 4,
        rgbaColor=rgba)


def apply_visuals(client, spec, *, table_frame, rng: np.random.Generator,
                  target_xy: Sequence[float] | None = None,
                  keep_out: Sequence[tuple[float, float, float]] = ()) -> VisualHandles:
    """Add `spec`'s distractors and background board to `client`; return the handles and the
    renderer settings. `target_xy`: the target object's (x, y) in the table frame (needed by
    distractors placed in the "target" frame; kept clear by all). `keep_out`: more (x, y, radius)
    circles in the table frame to keep clear."""
    fr = _frame(table_frame)
    h = VisualHandles(client=client, render_settings_kwargs=render_settings(spec.lighting, spec.camera_noise_std))
    circles = [tuple(map(float, c)) for c in keep_out]
    if target_xy is not None:
        circles.insert(0, (float(target_xy[0]), float(target_xy[1]), 0.0))
    for d in spec.distractors:
        if d.frame == "target":
            if target_xy is None:
                raise ValueError("a distractor is placed relative to the target (region.frame = \"target\"): "
                                 "pass target_xy to apply_visuals")
            origin = np.array(target_xy, dtype=float)
        else:
            origin = np.zeros(2)
        xy = _place(d, origin, circles, rng)
        wx, wy = fr.to_world(*xy)
        pos = [wx, wy, fr.cz + d.size / 2 + 1e-3]
        orn = client.getQuaternionFromEuler([0.0, 0.0, fr.yaw + d.yaw])
        vis = _visual_shape(client, d.shape, d.size, [*d.colour, 1.0])
        body = client.createMultiBody(baseMass=0, baseCollisionShapeIndex=-1, baseVisualShapeIndex=vis,
                                      basePosition=pos, baseOrientation=orn)
        h.distractor_ids.append(body)
        if d.motion == "moving" and d.amplitude > 0 and d.speed > 0:
            ang = fr.yaw + d.heading
            m = _Mover(body=body, p0=np.array(pos), axis=np.array([math.cos(ang), math.sin(ang), 0.0]),
                       amplitude=d.amplitude, omega=d.speed / d.amplitude, phase=d.phase, orientation=orn)
            h.movers.append(m)
            pos = m.position(0.0).tolist()
            client.resetBasePositionAndOrientation(body, pos, orn)
        h.distractor_positions.append(tuple(float(v) for v in pos))
    bg = spec.background
    if bg.kind == "board":
        bx, by = fr.to_world(fr.sx / 2 + bg.distance, 0.0)
        textured = bg.texture != "none"
        vis = _board_shape(client, bg.width, bg.height, [1.0, 1.0, 1.0, 1.0] if textured else [*bg.colour, 1.0])
        h.board_id = client.createMultiBody(
            baseMass=0, baseCollisionShapeIndex=-1, baseVisualShapeIndex=vis, basePosition=[bx, by, bg.height / 2],
            baseOrientation=client.getQuaternionFromEuler([0.0, 0.0, fr.yaw]))
        if textured:
            img = make_texture(bg.texture, bg.colour, bg.texture_colour, bg.texture_cells, bg.texture_seed)
            h.texture_id = _load_texture(client, img)
            client.changeVisualShape(h.board_id, -1, textureUniqueId=h.texture_id, rgbaColor=[1, 1, 1, 1])
    return h

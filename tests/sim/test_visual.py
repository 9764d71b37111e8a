"""Visual conditions in a tiny TinyRenderer scene (floor + table box, own DIRECT client):
half light halves the brightness, distractors and the board change the pixels where they are,
same spec + seed renders identically, moving distractors move as specified."""
from __future__ import annotations

import math
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pybullet
import pytest
from pybullet_utils.bullet_client import BulletClient

from studies.scenario import DistractorSpec, load_scenario
from sim.visual import (
    NOMINAL_AMBIENT, NOMINAL_DIFFUSE, NOMINAL_SPECULAR, apply_visuals, make_texture, render_settings,
    tiny_renderer_kwargs,
)

SCEN = Path(__file__).resolve().parents[2] / "scenarios" / "place_coffee"
TABLE = (0.62, 0.0, 0.72, 0.6, 1.2, 0.0)  # centre x, y, z of the top, size x, y, yaw
W, H = 128, 64
DOWN = ((0.1, 0.0, 1.5), (0.75, 0.0, 0.72))     # eye, target: looks down at the table, floor fills the view
FORWARD = ((-0.2, 0.0, 1.25), (1.4, 0.0, 0.9))  # looks across the table at what lies behind it


@pytest.fixture(scope="module")
def nominal():
    return load_scenario(SCEN / "nominal.toml")


def scene() -> BulletClient:
    c = BulletClient(pybullet.DIRECT)
    floor = c.createVisualShape(pybullet.GEOM_BOX, halfExtents=[20, 20, 0.01], rgbaColor=[0.55, 0.55, 0.52, 1])
    c.createMultiBody(0, -1, floor, basePosition=[0, 0, -0.01])
    top = c.createVisualShape(pybullet.GEOM_BOX, halfExtents=[0.3, 0.6, 0.02], rgbaColor=[0.6, 0.45, 0.3, 1])
    c.createMultiBody(0, -1, top, basePosition=[TABLE[0], TABLE[1], TABLE[2] - 0.02])
    return c


def render(c: BulletClient, settings: dict, cam=DOWN) -> np.ndarray:
    view = c.computeViewMatrix(cam[0], cam[1], [0, 0, 1])
    proj = c.computeProjectionMatrixFOV(60, W / H, 0.05, 20)
    _, _, rgb, _, _ = c.getCameraImage(W, H, view, proj, **tiny_renderer_kwargs(settings))
    return np.asarray(rgb, dtype=np.uint8).reshape(H, W, 4)[..., :3].copy()


def project(c: BulletClient, point, cam) -> tuple[float, float]:
    """World point -> (column, row) in the image, as getCameraImage renders it."""
    view = np.array(c.computeViewMatrix(cam[0], cam[1], [0, 0, 1])).reshape(4, 4).T
    proj = np.array(c.computeProjectionMatrixFOV(60, W / H, 0.05, 20)).reshape(4, 4).T
    clip = proj @ view @ np.array([*point, 1.0])
    ndc = clip[:3] / clip[3]
    return (ndc[0] + 1) / 2 * W, (1 - ndc[1]) / 2 * H


def build(spec, **kw):
    c = scene()
    h = apply_visuals(c, spec, table_frame=TABLE, rng=np.random.default_rng([spec.seed, 1]), **kw)
    return c, h


def distractor(**kw) -> DistractorSpec:
    d = dict(shape="box", size=0.12, colour=(0.9, 0.1, 0.1), x=0.0, y=0.0, yaw=0.0, frame="table",
             region_x=(-0.25, 0.25), region_y=(-0.5, 0.5), clearance=0.0, motion="static", speed=0.0,
             amplitude=0.0, heading=0.0, phase=0.0)
    d.update(kw)
    return DistractorSpec(**d)


def test_half_light_about_halves_the_mean_brightness(nominal):
    low = load_scenario(SCEN / "low_light.toml")
    c, h = build(nominal.episode(0))
    bright = render(c, h.render_settings_kwargs)
    c2, h2 = build(low.episode(0))
    dark = render(c2, h2.render_settings_kwargs)
    assert (bright == 255).mean() < 0.01  # the view is all lit geometry, no clear colour
    ratio = dark.mean() / bright.mean()
    assert 0.4 <= ratio <= 0.6, ratio
    assert h2.render_settings_kwargs["ambient"] == pytest.approx(0.5 * NOMINAL_AMBIENT)


def test_render_settings_contract(nominal):
    from robot_hal.pybullet_robot import RenderSettings

    s = render_settings(nominal.episode(0).lighting, 3.0)
    assert set(s) == {"light_direction", "light_color", "ambient", "diffuse", "specular", "shadow", "noise_std"}
    assert (s["ambient"], s["diffuse"], s["specular"]) == (NOMINAL_AMBIENT, NOMINAL_DIFFUSE, NOMINAL_SPECULAR)
    assert s["noise_std"] == 3.0 and s["light_color"] == [1.0, 1.0, 1.0]
    # the nominal scenario renders exactly like the robot's default settings (the demonstrations)
    for task in ("place_coffee", "open_microwave", "take_kettle", "retrieve_clothing"):
        spec = load_scenario(SCEN.parent / task / "nominal.toml").episode(0)
        kw = render_settings(spec.lighting, spec.camera_noise_std)
        assert RenderSettings(**kw) == RenderSettings(), task
    low = load_scenario(SCEN / "low_light.toml").episode(0)
    assert RenderSettings(**render_settings(low.lighting, 0.0)).ambient == pytest.approx(0.5 * NOMINAL_AMBIENT)


def test_a_distractor_changes_the_pixels_where_it_is(nominal):
    spec = nominal.episode(0)
    c, h = build(spec)
    base = render(c, h.render_settings_kwargs)
    with_d = replace(spec, distractors=(distractor(x=0.1, y=-0.2),))
    c2, h2 = build(with_d)
    img = render(c2, h2.render_settings_kwargs)
    changed = np.abs(img.astype(int) - base).sum(-1) > 30
    assert 0.002 < changed.mean() < 0.2
    rows, cols = np.nonzero(changed)
    col, row = project(c2, h2.distractor_positions[0], DOWN)
    assert abs(cols.mean() - col) < 6 and abs(rows.mean() - row) < 6
    assert img[changed][:, 0].mean() > img[changed][:, 1].mean() + 40  # it is red
    x, y, z = h2.distractor_positions[0]
    assert (x, y) == pytest.approx((TABLE[0] + 0.1, -0.2)) and z == pytest.approx(TABLE[2] + 0.06, abs=2e-3)
    assert c2.getNumBodies() == c.getNumBodies() + 1
    h2.remove()
    assert c2.getNumBodies() == c.getNumBodies()


def test_the_board_changes_the_background_pixels(nominal):
    board = load_scenario(SCEN / "unseen_background.toml").episode(0)
    c, h = build(nominal.episode(0))
    base = render(c, h.render_settings_kwargs, FORWARD)
    c2, h2 = build(board)
    img = render(c2, h2.render_settings_kwargs, FORWARD)
    changed = np.abs(img.astype(int) - base).sum(-1) > 30
    assert changed[: H // 2].mean() > 0.5           # the top of the view: behind the table
    assert changed[-H // 6:].mean() < 0.05          # the table and floor in front stay
    blue = img[changed]
    assert blue[:, 2].mean() > blue[:, 0].mean() + 60  # the board is blue
    textured = replace(board, background=replace(board.background, texture="checker", texture_colour=(1.0, 1.0, 1.0)))
    c3, h3 = build(textured)
    tex = render(c3, h3.render_settings_kwargs, FORWARD)
    region = tex[changed].astype(int)
    assert h3.texture_id is not None and region.std(0).max() > 40  # two colours, not one
    assert (region[:, 0] > 150).mean() > 0.1 and (region[:, 0] < 100).mean() > 0.1
    row = H // 4  # a row across the board: the 8 checker cells show as many light/dark changes
    light = tex[row, changed[row], 0] > 128
    assert np.count_nonzero(light[1:] != light[:-1]) >= 5


def test_same_spec_and_seed_render_identically(nominal):
    for spec in (nominal.episode(5), load_scenario(SCEN / "visual_distractor.toml").episode(3)):
        c1, h1 = build(spec)
        a = render(c1, h1.render_settings_kwargs, FORWARD)
        c, h = build(spec)
        b = render(c, h.render_settings_kwargs, FORWARD)
        assert np.array_equal(a, b)


def test_moving_distractors_oscillate_with_the_given_speed_and_amplitude(nominal):
    d = distractor(motion="moving", speed=0.1, amplitude=0.08, heading=math.pi / 2, phase=0.3, x=0.0, y=0.1)
    c, h = build(replace(nominal.episode(0), distractors=(d,)))
    (m,) = h.movers
    ts = np.arange(0, 10, 1 / 240)
    ps = []
    for t in ts:
        h.update(float(t))
        ps.append(c.getBasePositionAndOrientation(h.distractor_ids[0])[0])
    ps = np.array(ps)
    centre = np.array([TABLE[0], 0.1])
    assert np.abs(ps[:, 0] - centre[0]).max() < 1e-6                  # heading +y in the table frame
    assert np.abs(ps[:, 1] - centre[1]).max() == pytest.approx(0.08, abs=1e-4)
    speed = np.linalg.norm(np.diff(ps, axis=0), axis=1) * 240
    assert speed.max() == pytest.approx(0.1, rel=1e-3)
    assert ps[0, 1] == pytest.approx(0.1 + 0.08 * math.sin(0.3))


def test_distractors_keep_clear_of_the_target(nominal):
    d = distractor(size=0.06, clearance=0.05, x=0.0, y=0.0, region_x=(-0.2, 0.2), region_y=(-0.4, 0.4))
    spec = replace(nominal.episode(0), distractors=(d, replace(d, x=0.3, y=0.3, motion="moving", amplitude=0.1, speed=0.1)))
    c, h = build(spec, target_xy=(0.0, 0.0), keep_out=[(0.3, 0.3, 0.05)])
    for pos in h.distractor_positions:
        lx, ly = pos[0] - TABLE[0], pos[1] - TABLE[1]
        assert math.hypot(lx, ly) >= 0.05 + 0.03
    again = build(spec, target_xy=(0.0, 0.0), keep_out=[(0.3, 0.3, 0.05)])[1]
    assert again.distractor_positions == h.distractor_positions  # re-placement is seeded
    with pytest.raises(ValueError, match="target_xy"):
        build(replace(spec, distractors=(replace(d, frame="target"),)))
    impossible = replace(d, clearance=0.9)
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        build(replace(spec, distractors=(impossible,)), target_xy=(0.0, 0.0))
    assert any("clearance" in str(x.message) for x in w)


def test_procedural_textures():
    a, b = (0.1, 0.25, 0.8), (1.0, 1.0, 1.0)
    chk = make_texture("checker", a, b, 8, 0, size=64)
    colours, counts = np.unique(chk.reshape(-1, 3), axis=0, return_counts=True)
    assert len(colours) == 2 and counts[0] == counts[1]
    assert not np.array_equal(chk[0, 0], chk[0, 8]) and np.array_equal(chk[0, 0], chk[8, 8])
    st = make_texture("stripes", a, b, 4, 0, size=64)
    assert np.array_equal(st[0], st[-1]) and len(np.unique(st[0], axis=0)) == 2
    n1, n2 = make_texture("noise", a, b, 8, 1, size=64), make_texture("noise", a, b, 8, 1, size=64)
    assert np.array_equal(n1, n2) and not np.array_equal(n1, make_texture("noise", a, b, 8, 2, size=64))
    with pytest.raises(ValueError):
        make_texture("plaid", a, b, 8, 0)


def test_table_frame_objects_and_yaw_are_honoured(nominal):
    from sim.tasks import TableFrame

    frame = TableFrame(center=(1.0, 0.5, 0.7), size=(0.6, 1.2), yaw=math.pi / 2)
    spec = replace(load_scenario(SCEN / "unseen_background.toml").episode(0), distractors=(distractor(x=0.1, y=0.0),))
    c = scene()
    h = apply_visuals(c, spec, table_frame=frame, rng=np.random.default_rng(0))
    x, y, z = h.distractor_positions[0]
    assert (x, y, z) == pytest.approx((1.0, 0.6, 0.7 + 0.06 + 1e-3))  # table +x is world +y here
    bx, by, bz = c.getBasePositionAndOrientation(h.board_id)[0]
    d = spec.background.distance
    assert (bx, by, bz) == pytest.approx((1.0, 0.5 + 0.3 + d, spec.background.height / 2))

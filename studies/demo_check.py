"""Does a demonstration set teach one way to do its task? `msarnn check-data DIR` (docs/datasets.md, "One way").

    report = check_ways(load_demos("data/take_kettle"))
    print(report.verdict)        # one line with the numbers
    report.ways, report.labels   # distinct ways; the way of every episode at the most divided step

A regressor trained with a squared error averages what its demonstrations do in one situation. When
the demonstrations reach the same goal in incompatible ways (the mirror elbow branches of a 7-joint
arm, say) and which way is not visible in the scene, the average is a pose no demonstration has.
Two checks, on the arm part of the motor vector (robot_hal.interface.ARM for the 13-D layout, every
dimension otherwise), with every episode resampled to `PHASES` samples along its arm's own path
(normalized joint-space arc length, `resample_along_path`), so that demonstrations that take one
path at different tempos — a drive that lasts longer from further away, the arm reaching when the
base arrives (`collect --tempo cruise`) — compare as one way; a branch is a different path:

1. **Ways.** At every phase sample, the episodes' configurations are grouped by single linkage:
   two episodes are in one group when a chain of episodes joins them, each link closer than `gap`
   rad in every joint (max-abs). Continuous variation over the scenes chains into one group;
   branches separated by more than `gap` stay apart. Groups of at least `min_share` of the episodes
   (and 2) are ways; smaller ones are counted as outliers. The report names the phase with the most
   ways and each episode's way there.
2. **Predictable from the scene.** The scene is what the cameras see at the first step (both eyes,
   grey, area-averaged to 16×32). For every episode the nearest other episode in that space is its
   scene neighbour; the pair is "unpredictable" when their arm trajectories lie more than `gap` apart
   (max over phase and joint): nearly the same scene, far-apart motions.

Verdict: "one way" when there is one way and no unpredictable pair; otherwise a WARNING line with
the counts. Reads this project's episode folders and LeRobot v3.0 datasets (dataio). numpy only.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Sequence

import cv2
import numpy as np

from robot_hal.interface import ARM, MOTOR_DOF

PHASES = 50
GAP = 1.0           # rad: configurations farther apart than this in some joint are different ways
MIN_SHARE = 0.05    # a group needs this share of the episodes (and at least 2) to count as a way
SCENE_SIZE = (16, 32)


@dataclass
class Demo:
    """One demonstration as the check sees it: motor (T, D) and the first frame of each eye (H, W, 3) uint8."""

    name: str
    motor: np.ndarray
    left0: np.ndarray
    right0: np.ndarray


@dataclass
class WaysReport:
    episodes: int
    dims: str                        # which motor dimensions were compared
    ways: int                        # distinct ways (groups of at least min_share) at the most divided phase
    groups: int                      # all groups there, outliers' included
    phase_step: int                  # the median control step at which the episodes reach that phase
    way_sizes: list[int]             # episodes per way there, largest first
    outliers: int                    # episodes in groups smaller than a way there
    labels: dict[str, int]           # episode name -> way index (-1: outlier) there
    spread: float                    # rad: the largest max-abs difference between two episodes in one way
    unpredictable: list[tuple[str, str, float, float]] = field(default_factory=list)
    # (episode, its scene neighbour, scene distance, trajectory distance [rad]) for each unpredictable pair
    gap: float = GAP

    @property
    def ok(self) -> bool:
        return self.groups == 1 and not self.unpredictable

    @property
    def verdict(self) -> str:
        n_unp = len(self.unpredictable)
        if self.ok:
            return (f"one way: {self.episodes} demonstrations, one group of arm configurations at every phase "
                    f"(gap {self.gap:g} rad; largest spread {self.spread:.2f} rad); every episode's nearest scene "
                    f"moves within {self.gap:g} rad of it")
        sizes = "/".join(str(s) for s in self.way_sizes) or "no two alike"
        return (f"WARNING: {self.ways} ways ({sizes} episodes, {self.outliers} outliers) at step ~{self.phase_step}; "
                f"{n_unp} of {self.episodes} episodes move > {self.gap:g} rad away from their nearest scene's "
                f"demonstration: the way is {'not ' if n_unp else ''}predictable from the scene"
                + ("" if n_unp else " (the scenes differ), but a squared-error policy still has to tell them apart"))

    def to_dict(self) -> dict:
        return {"episodes": self.episodes, "dims": self.dims, "ways": self.ways, "groups": self.groups, "phase_step": self.phase_step,
                "way_sizes": self.way_sizes, "outliers": self.outliers, "spread_rad": round(self.spread, 4),
                "gap_rad": self.gap, "labels": self.labels, "ok": self.ok, "verdict": self.verdict,
                "unpredictable": [{"episode": a, "neighbour": b, "scene_distance": round(s, 4),
                                   "trajectory_distance_rad": round(d, 4)} for a, b, s, d in self.unpredictable]}


# ---------------------------------------------------------------------- loading
def load_demos(data_dir: str | Path) -> list[Demo]:
    """Every episode of a dataset folder (episode_*.npz) or a LeRobot v3.0 dataset, as Demos."""
    from dataio.dataset import list_episodes, load_episode
    from dataio.lerobot_format import is_lerobot_dataset, read_lerobot

    if is_lerobot_dataset(data_dir):
        pairs: Iterable = read_lerobot(data_dir)
    else:
        pairs = ((p.name, load_episode(p)) for p in list_episodes(data_dir))
    return [Demo(name, np.asarray(ep.motor, dtype=np.float64), ep.left[0], ep.right[0]) for name, ep in pairs]


# ---------------------------------------------------------------------- the check
def arm_dims(dim: int) -> tuple[slice, str]:
    """The motor dimensions compared: the arm joints of the project's 13-D layout, else all."""
    if dim == MOTOR_DOF:
        return ARM, f"arm joints (motor {ARM.start}..{ARM.stop - 1})"
    return slice(0, dim), f"all {dim} motor dimensions"


def _interp_over(x: np.ndarray, param: np.ndarray, n: int) -> np.ndarray:
    """(T, D) → (n, D): x linearly interpolated at n even samples of its increasing (T,) parameter [0, 1]."""
    u = np.linspace(0.0, 1.0, n)
    return np.stack([np.interp(u, param, x[:, d]) for d in range(x.shape[1])], axis=1)


def resample(x: np.ndarray, n: int = PHASES) -> np.ndarray:
    """(T, D) → (n, D): linear interpolation over normalized time [0, 1]."""
    return _interp_over(x, np.linspace(0.0, 1.0, len(x)), n)


def path_fraction(x: np.ndarray) -> np.ndarray | None:
    """(T,) the normalized arc length [0 .. 1] of the path x (T, D) traces at every step (Euclidean in
    D), strictly increasing through holds; None for a path that never moves."""
    step = np.linalg.norm(np.diff(x, axis=0), axis=1)
    total = float(step.sum())
    if len(x) < 2 or total < 1e-9:
        return None
    s = np.concatenate([[0.0], np.cumsum(step)]) / total
    return (s + np.arange(len(s)) * 1e-12) / (1.0 + (len(s) - 1) * 1e-12)


def resample_along_path(x: np.ndarray, n: int = PHASES) -> np.ndarray:
    """(T, D) → (n, D): linear interpolation over `path_fraction`, so holds and tempo drop out; a
    path that never moves is resampled over time (`resample`)."""
    s = path_fraction(x)
    return resample(x, n) if s is None else _interp_over(x, s, n)


def phase_to_step(x: np.ndarray, phase: int, n: int = PHASES) -> int:
    """The control step at which the path x (T, D) reaches phase sample `phase` of `n`."""
    s = path_fraction(x)
    u = phase / (n - 1)
    if s is None:
        return int(round(u * (len(x) - 1)))
    return int(min(len(x) - 1, np.searchsorted(s, u - 1e-9)))


def single_linkage(points: np.ndarray, gap: float) -> np.ndarray:
    """(E, D) → (E,) group labels 0.. (largest group first): connected components of 'max-abs distance < gap'."""
    e = len(points)
    d = np.abs(points[:, None, :] - points[None, :, :]).max(-1)
    parent = np.arange(e)

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for i, j in zip(*np.nonzero(np.triu(d < gap, 1))):
        ri, rj = find(int(i)), find(int(j))
        if ri != rj:
            parent[max(ri, rj)] = min(ri, rj)
    roots = np.array([find(i) for i in range(e)])
    order = sorted(set(roots.tolist()), key=lambda r: (-int((roots == r).sum()), r))
    relabel = {r: k for k, r in enumerate(order)}
    return np.array([relabel[r] for r in roots])


def scene_vector(demo: Demo) -> np.ndarray:
    """The first frame of both eyes, grey, area-averaged to SCENE_SIZE, in [0, 1], flattened."""
    h, w = SCENE_SIZE
    out = []
    for img in (demo.left0, demo.right0):
        grey = np.asarray(img, dtype=np.float32).mean(-1) / 255.0
        out.append(cv2.resize(grey, (w, h), interpolation=cv2.INTER_AREA).ravel())
    return np.concatenate(out)


def check_ways(demos: Sequence[Demo], gap: float = GAP, min_share: float = MIN_SHARE) -> WaysReport:
    """The two checks of the module docstring over `demos` (at least 2, one motor width)."""
    if len(demos) < 2:
        raise ValueError(f"the check needs at least 2 demonstrations, got {len(demos)}")
    if not (np.isfinite(gap) and gap > 0):
        raise ValueError(f"gap {gap!r}: must be a finite number > 0 (rad)")
    widths = {d.motor.shape[1] for d in demos}
    if len(widths) != 1:
        raise ValueError(f"the demonstrations have motor vectors of different widths {sorted(widths)}")
    dims, dims_name = arm_dims(widths.pop())
    traj = np.stack([resample_along_path(d.motor[:, dims]) for d in demos])  # (E, PHASES, J)
    names = [d.name for d in demos]
    e = len(demos)
    need = max(2, int(np.ceil(min_share * e)))
    best = None  # (groups, ways, phase, labels, sizes): the phase with the most groups
    for k in range(PHASES):
        labels = single_linkage(traj[:, k], gap)
        sizes = np.bincount(labels)
        key = (len(sizes), int((sizes >= need).sum()))
        if best is None or key > best[:2]:
            best = (*key, k, labels, sizes)
    groups, ways, phase, labels, sizes = best
    way_of = np.where(sizes[labels] >= need, labels, -1)
    spread = 0.0  # the largest difference inside one way, over every phase
    for w in range(ways):
        sub = traj[way_of == w]
        spread = max(spread, float(np.abs(sub[:, None] - sub[None, :]).max()))
    scenes = np.stack([scene_vector(d) for d in demos])
    sd = np.sqrt(((scenes[:, None] - scenes[None, :]) ** 2).mean(-1))
    np.fill_diagonal(sd, np.inf)
    unpredictable = []
    for i in range(e):
        j = int(np.argmin(sd[i]))
        td = float(np.abs(traj[i] - traj[j]).max())
        if td > gap:
            unpredictable.append((names[i], names[j], float(sd[i, j]), td))
    return WaysReport(episodes=e, dims=dims_name, ways=ways, groups=groups,
                      phase_step=int(np.median([phase_to_step(d.motor[:, dims], phase) for d in demos])),
                      way_sizes=[int(v) for v in sorted(sizes[sizes >= need], reverse=True)],
                      outliers=int(sizes[sizes < need].sum()),
                      labels={n: int(w) for n, w in zip(names, way_of)}, spread=spread,
                      unpredictable=unpredictable, gap=gap)

"""The scripts' tests load each script from its file: scripts/ is not a package. A plain module, not a
conftest.py: a second conftest.py would shadow tests/msarnn/conftest.py for any later `from conftest import`."""
import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def load_script(name: str):
    """load_script("ship_checkpoint") → the module scripts/ship_checkpoint.py."""
    spec = importlib.util.spec_from_file_location(name, ROOT / "scripts" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def write_task_episode(folder: Path, task: str, t: int = 4) -> Path:
    """One tiny episode of `task` in `folder` (for the scripts' other-task refusals)."""
    import numpy as np

    from dataio.dataset import Episode, episode_path, write_episode

    frames = np.zeros((t, 16, 32, 3), np.uint8)
    motor = np.zeros((t, 13), np.float32)
    meta = {"schema_version": 1, "package_version": "test", "task": task, "seed": 0, "stage_names": ["done"],
            "control_rate_hz": 10.0}
    write_episode(episode_path(folder, 0), Episode(left=frames, right=frames, motor=motor, target=motor,
                                                   stages=np.zeros((t, 1), bool), meta=meta))
    return folder


def run_script(name: str, *args: str, timeout: float = 120):
    """scripts/<name>.py run with `args` in a fresh interpreter → its CompletedProcess (text, captured)."""
    import subprocess
    import sys

    return subprocess.run([sys.executable, str(ROOT / "scripts" / f"{name}.py"), *map(str, args)],
                          capture_output=True, text=True, timeout=timeout)


def tk_policy_on(data) -> list[str]:
    """The arguments that point a diagnostic script at the shipped take_kettle checkpoint and `data`."""
    return ["--policy", str(ROOT / "checkpoints" / "take_kettle" / "msa"), "--data", str(data)]

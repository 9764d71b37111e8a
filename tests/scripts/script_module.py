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

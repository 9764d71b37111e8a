"""The robot hardware-abstraction layer (see robot_hal/interface.py for the contract)."""
import importlib.util as _util

if _util.find_spec("pybullet") is not None:  # the twin's engine, imported once without its banner
    import robot_hal.bullet  # noqa: F401

"""Tasks of the twin. Importing this package registers every task module listed in `_TASK_MODULES`."""
from importlib import import_module

import robot_hal.bullet  # noqa: F401  (the task modules' `import pybullet` then finds it loaded, without its banner)
from sim.tasks.base import TASK_REGISTRY, TAUGHT_LATERAL, TAUGHT_PLACEMENT, UNSEEN_LATERAL, UNSEEN_PLACEMENT, TableFrame, Task, TaskConfig, register

_TASK_MODULES = ("place_coffee", "open_microwave", "take_kettle", "retrieve_clothing")
TASK_NAMES = _TASK_MODULES

for _name in _TASK_MODULES:  # each module registers its Task subclass with @register
    import_module(f"sim.tasks.{_name}")

__all__ = ["TASK_REGISTRY", "TASK_NAMES", "TAUGHT_LATERAL", "UNSEEN_LATERAL", "TAUGHT_PLACEMENT", "UNSEEN_PLACEMENT", "TableFrame", "Task", "TaskConfig", "register"]

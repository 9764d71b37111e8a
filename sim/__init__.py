"""The PyBullet digital twin: world, tasks, experts, scenarios, datasets, sweeps."""
import robot_hal  # noqa: F401  (imports PyBullet without its banner before any sim module does)

"""The file layer, below the twin (sim) and the policy (msarnn): it imports neither, nor torch nor pybullet.

    atomic.py          atomic writes (a killed job never leaves a half file)
    dataset.py         the episode dataset format (episode_*.npz + meta.json)
    lerobot_format.py  the same episodes as a LeRobot v3.0 dataset
    progress.py        progress bars (tqdm) for every long job
    errors.py          InputError and the readers' shared checks (docs/bad-input.md)
    typed_toml.py      the one typed-TOML loader: type hints drive parsing, errors name the file and key
"""

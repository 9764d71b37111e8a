"""Self-describing checkpoints: safetensors weights + optimizer state + a JSON description.

    save_checkpoint(run / "checkpoints" / "step_00001000", model, normalizer, step=1000,
                    train_config=cfg, optimizer=opt)
    ckpt = load_checkpoint(run)                # a checkpoint folder, or a run folder (its latest)
    model = ckpt.build_model()                 # MSARNN (or a baseline, msarnn.baselines) with the weights, eval mode
    ckpt.check_model_config(expected_cfg)      # CheckpointError naming both sides on mismatch

A checkpoint is one folder:
    model.safetensors      the model state_dict (weights and BatchNorm running statistics), float32
    optimizer.safetensors  Adam's per-parameter tensors ("state/<i>/<name>"), param_groups as JSON
                           in the safetensors metadata (absent for weights-only checkpoints)
    checkpoint.json        format, package_version, step, variant, image_size [H, W], num_points,
                           hidden sizes, the full model config, motor normalization stats
                           (mean/std per DoF), recipe, the resolved training config, metrics,
                           data (folder, training and validation episode file names)
The folder is written under a temporary name and renamed into place, so a checkpoint that exists
is complete; a killed save leaves at most a `*.tmp-*` folder, ignored and cleaned up later.
"""
from __future__ import annotations

import json
import os
import shutil
import tempfile
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path

import torch
from safetensors.torch import load_file, save_file
from safetensors import safe_open

from msarnn.config import VARIANTS, ConfigError, ModelConfig, TrainConfig, validate
from msarnn.config_io import config_to_dict, model_config_from_dict
from msarnn.baselines import BASELINE_VARIANTS
from msarnn.data import MotorNormalizer, dataset_task
from dataio.atomic import apply_umask
from dataio.errors import decode_utf8, is_finite_number

CHECKPOINT_FORMAT = 1
MODEL_FILE = "model.safetensors"
OPTIM_FILE = "optimizer.safetensors"
META_FILE = "checkpoint.json"
STEP_PREFIX = "step_"
#: checkpoint.json's top-level fields: required ones, then optional ones (a description, not read back)
REQUIRED_META = ("format", "step", "variant", "image_size", "num_points", "model", "normalization")
OPTIONAL_META = ("package_version", "torch_version", "hidden", "recipe", "train_config", "metrics", "data", "task",
                 "point_convention", "control_rate_hz")
#: the rate assumed for a checkpoint written before control_rate_hz was recorded (every dataset then was 10 Hz)
LEGACY_CONTROL_RATE_HZ = 10.0


class CheckpointError(ValueError):
    """A checkpoint is missing, incomplete, or does not match what the caller expects."""


def package_version() -> str:
    try:
        return metadata.version("stereo-msarnn")
    except metadata.PackageNotFoundError:  # pragma: no cover - running from a bare source tree
        return "0+unknown"


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:  # pragma: no cover - platforms without directory fds
        return
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _optimizer_tensors(optimizer: torch.optim.Optimizer) -> tuple[dict[str, torch.Tensor], dict]:
    sd = optimizer.state_dict()
    tensors = {}
    for idx, st in sd["state"].items():
        for name, value in st.items():
            if not isinstance(value, torch.Tensor):
                value = torch.tensor(value)
            tensors[f"state/{idx}/{name}"] = value.detach().cpu().contiguous()
    return tensors, {"param_groups": sd["param_groups"]}


def check_resume_data(restored: "Checkpoint | None", data_dir: str | Path, run_dir: str | Path,
                      train_episodes: list[str], val_episodes: list[str]) -> str:
    """The dataset's fingerprint (dataio.fingerprint), after refusing to resume `restored` on other data:
    another fingerprint (checkpoints since issue 22), or else another train/validation split. One line
    naming both datasets."""
    from dataio.fingerprint import dataset_fingerprint

    fp = dataset_fingerprint(data_dir)
    then = (restored.meta.get("data") or {}) if restored is not None else {}
    if not then:
        return fp
    differs = (then.get("fingerprint") not in (None, fp) or
               then.get("train_episodes", train_episodes) != train_episodes or then.get("val_episodes", val_episodes) != val_episodes)
    if differs:
        raise CheckpointError(
            f"{run_dir}: cannot resume on other data: {restored.path.name} was trained on {then.get('dir')} "
            f"({len(then.get('train_episodes', []))} + {len(then.get('val_episodes', []))} episodes, {then.get('fingerprint', 'no fingerprint')}), "
            f"--data is {data_dir} ({len(train_episodes)} + {len(val_episodes)} episodes, {fp}); "
            f"use another --out, or the --data it was trained on")
    return fp


def save_checkpoint(directory: str | Path, model: torch.nn.Module, normalizer: MotorNormalizer, *, step: int,
                    train_config: TrainConfig | None = None, optimizer: torch.optim.Optimizer | None = None,
                    metrics: dict | None = None, data: dict | None = None,
                    extra: dict[str, dict[str, torch.Tensor]] | None = None) -> Path:
    """Write a complete checkpoint folder atomically (tmp folder + rename). Returns its path. `extra`: more
    safetensors files of the training state that are not the model ({file name: tensors}, e.g. the object
    probe of stage 2, msarnn.object_probe); the policy never reads them."""
    directory = Path(directory)
    directory.parent.mkdir(parents=True, exist_ok=True)
    cfg = model.config   # ModelConfig (MSARNN) or a baseline's (msarnn.baselines.config)
    tmp = Path(tempfile.mkdtemp(prefix=directory.name + ".tmp-", dir=directory.parent))
    apply_umask(tmp, directory=True)  # mkdtemp makes 0700; a checkpoint is as readable as any file the user writes
    try:
        state = {k: v.detach().cpu().contiguous() for k, v in model.state_dict().items()}
        save_file(state, str(tmp / MODEL_FILE), metadata={"step": str(step), "variant": cfg.variant})
        if optimizer is not None:
            tensors, groups = _optimizer_tensors(optimizer)
            save_file(tensors, str(tmp / OPTIM_FILE), metadata={"step": str(step), "param_groups": json.dumps(groups["param_groups"])})
        for name, tensors in (extra or {}).items():
            save_file({k: v.detach().cpu().contiguous() for k, v in tensors.items()}, str(tmp / name),
                      metadata={"step": str(step)})
        meta = {
            "format": CHECKPOINT_FORMAT,
            "package_version": package_version(),
            "torch_version": torch.__version__,
            "step": int(step),
            "variant": cfg.variant,
            "image_size": [cfg.image_height, cfg.image_width],
            "num_points": cfg.num_points,
            **({"hidden": {"point": cfg.point_hidden, "motor": cfg.motor_hidden,
                           "high": 2 * cfg.point_hidden + cfg.motor_hidden}} if isinstance(cfg, ModelConfig) else {}),
            "model": config_to_dict(cfg),
            "normalization": {"kind": "zscore", **normalizer.to_dict()},
            "recipe": train_config.recipe if train_config is not None else None,
            "train_config": config_to_dict(train_config) if train_config is not None else None,
            "metrics": metrics or {},
            "data": data or {},
            "task": (data or {}).get("task"),   # what the policy was trained to do (rollouts check it)
            # the rate of its training data: the online policy refuses a robot running at another one
            "control_rate_hz": (data or {}).get("control_rate_hz"),
            "point_convention": "(row, col) in [0, 1]: row = h/(H-1) from the top, col = w/(W-1) from the left",
        }
        with open(tmp / META_FILE, "w") as f:
            json.dump(meta, f, indent=2)
            f.flush()
            os.fsync(f.fileno())
        for f in tmp.iterdir():  # safetensors writes 0600; give every file the mode the umask says
            apply_umask(f)
        _fsync_dir(tmp)
        if directory.exists():  # re-saving the same step: move the old one aside first
            old = directory.with_name(directory.name + ".old-" + tmp.name[-8:])
            os.replace(directory, old)
            os.replace(tmp, directory)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, directory)
        _fsync_dir(directory.parent)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return directory


def step_checkpoints(run_dir: str | Path) -> list[Path]:
    """Complete step_* checkpoint folders under run_dir/checkpoints, oldest first."""
    root = Path(run_dir) / "checkpoints"
    if not root.is_dir():
        return []
    found = [p for p in root.iterdir() if p.is_dir() and p.name.startswith(STEP_PREFIX)
             and ".tmp-" not in p.name and ".old-" not in p.name and (p / META_FILE).is_file()]
    return sorted(found, key=lambda p: int(p.name[len(STEP_PREFIX):]))


def step_dir(run_dir: str | Path, step: int) -> Path:
    return Path(run_dir) / "checkpoints" / f"{STEP_PREFIX}{step:08d}"


def prune_checkpoints(run_dir: str | Path, keep: int, keep_steps: tuple[int, ...] = ()) -> None:
    """Keep the `keep` newest step checkpoints (and those of `keep_steps`, e.g. the end of stage 1); remove
    older ones and stale temporary folders."""
    ckpts = [p for p in step_checkpoints(run_dir) if p.name not in {step_dir(run_dir, s).name for s in keep_steps}]
    for p in ckpts[:-keep] if keep > 0 else ckpts:
        shutil.rmtree(p, ignore_errors=True)
    root = Path(run_dir) / "checkpoints"
    if root.is_dir():
        for p in root.iterdir():
            if ".tmp-" in p.name or ".old-" in p.name:
                shutil.rmtree(p, ignore_errors=True)


def resolve_checkpoint_dir(path: str | Path) -> Path:
    """A checkpoint folder as is; a run folder → its newest step checkpoint."""
    path = Path(path)
    if (path / META_FILE).is_file():
        return path
    ckpts = step_checkpoints(path)
    if ckpts:
        return ckpts[-1]
    if not path.exists():
        raise CheckpointError(f"{path}: no such checkpoint or run folder")
    raise CheckpointError(f"{path}: neither a checkpoint folder (no {META_FILE}) nor a run folder with checkpoints/step_*")


def checkpoint_task(meta: dict) -> str | None:
    """The task a checkpoint was trained on (its description's `task`, else `data.task`), or None."""
    return meta.get("task") or (meta.get("data") or {}).get("task")


def task_mismatch(meta: dict, ckpt_dir: Path | str, data_dir: Path | str) -> str | None:
    """None when the demonstrations in `data_dir` are of the task the checkpoint was trained on (or either is
    unknown); else one line naming both, for tools that read a checkpoint beside a dataset."""
    task, trained = dataset_task(data_dir), checkpoint_task(meta)
    if task is not None and trained is not None and task != trained:
        return f"{data_dir} holds {task} demonstrations; {ckpt_dir} was trained on {trained}"
    return None


def checkpoint_control_rate(meta: dict, path: Path | str = "checkpoint") -> tuple[float, str | None]:
    """(control rate [Hz] of the training data, note). A checkpoint from before the rate was recorded
    gets LEGACY_CONTROL_RATE_HZ and a note saying so (None when the rate is recorded); the note is
    kept on the policy (`control_rate_note`) and shown when a robot's rate is refused."""
    rate = meta.get("control_rate_hz")
    if rate is not None:
        return float(rate), None
    return LEGACY_CONTROL_RATE_HZ, (f"{path}: checkpoint.json records no control_rate_hz (written before the rate "
                                    f"was recorded); assuming {LEGACY_CONTROL_RATE_HZ:g} Hz, the rate of every "
                                    f"dataset of that time")


@dataclass
class Checkpoint:
    path: Path
    meta: dict
    model_config: ModelConfig
    normalizer: MotorNormalizer
    state_dict: dict[str, torch.Tensor] = field(repr=False)

    @property
    def step(self) -> int:
        return int(self.meta["step"])

    def check_model_config(self, expected: ModelConfig, what: str = "the requested model") -> None:
        """Raise CheckpointError listing every architecture field that differs (variant first)."""
        a, b = config_to_dict(self.model_config), config_to_dict(expected)
        diffs = [k for k in a if a[k] != b[k]]
        if diffs:
            diffs.sort(key=lambda k: k != "variant")
            detail = "; ".join(f"{k}: checkpoint has {a[k]!r}, {what} has {b[k]!r}" for k in diffs)
            raise CheckpointError(f"{self.path}: checkpoint does not match {what} ({detail})")

    def build_model(self, device: str | torch.device = "cpu"):
        if self.model_config.variant in BASELINE_VARIANTS:
            from msarnn.baselines import build_model

            model = build_model(self.model_config)
            load_weights(model, self)
            return model.to(device).eval()
        from msarnn.model import MSARNN

        # the description's sizes are bounded at load (msarnn.config.SIZE_LIMITS), so this cannot ask for terabytes
        model = MSARNN(self.model_config)
        load_weights(model, self)
        return model.to(device).eval()


def read_meta(d: Path) -> tuple[dict, ModelConfig, MotorNormalizer]:
    """checkpoint.json of folder `d`, validated field by field; CheckpointError names file and field."""
    f = d / META_FILE
    try:
        meta = json.loads(decode_utf8(f.read_bytes(), f, CheckpointError))
    except OSError as e:
        raise CheckpointError(f"{f}: unreadable checkpoint description ({e.strerror or e})") from None
    except (json.JSONDecodeError, RecursionError) as e:
        raise CheckpointError(f"{f}: not valid JSON ({e})") from None
    return (meta, *validate_meta(meta, f))


def validate_meta(meta, f: Path) -> tuple[ModelConfig, MotorNormalizer]:
    """Check every top-level field of a checkpoint description; returns its model config and normalizer."""
    def bad(field: str, msg: str) -> CheckpointError:
        return CheckpointError(f"{f}: field {field!r}: {msg}")

    if not isinstance(meta, dict):
        raise CheckpointError(f"{f}: expected a JSON object, got {type(meta).__name__}")
    unknown = sorted(set(meta) - set(REQUIRED_META) - set(OPTIONAL_META))
    if unknown:
        raise bad(unknown[0], f"unknown field; allowed: {', '.join(REQUIRED_META + OPTIONAL_META)}")
    missing = [k for k in REQUIRED_META if k not in meta]
    if missing:
        raise bad(missing[0], f"required field is missing (required: {', '.join(REQUIRED_META)})")
    if meta["format"] != CHECKPOINT_FORMAT or isinstance(meta["format"], bool):
        raise bad("format", f"{meta['format']!r}; this version reads format {CHECKPOINT_FORMAT}")
    step = meta["step"]
    if not isinstance(step, int) or isinstance(step, bool) or not 0 <= step < 2**63:
        raise bad("step", f"expected an integer >= 0, got {step!r}")
    if meta["variant"] not in VARIANTS + BASELINE_VARIANTS:
        raise bad("variant", f"{meta['variant']!r} is not allowed; allowed: {', '.join(VARIANTS + BASELINE_VARIANTS)}")
    for key in ("task", "recipe", "package_version", "torch_version", "point_convention"):
        if meta.get(key) is not None and not (isinstance(meta[key], str) and meta[key]):
            raise bad(key, f"expected a non-empty string or null, got {meta[key]!r}")
    rate = meta.get("control_rate_hz")
    if rate is not None and not (is_finite_number(rate) and not isinstance(rate, bool) and rate > 0):
        raise bad("control_rate_hz", f"expected a number > 0 (Hz) or null, got {rate!r}")
    for key in ("hidden", "metrics", "data"):
        if key in meta and not isinstance(meta[key], dict):
            raise bad(key, f"expected an object, got {meta[key]!r}")
    tc = meta.get("train_config")
    if tc is not None and not (isinstance(tc, dict) and all(isinstance(v, dict) for k, v in tc.items() if k != "recipe")):
        raise bad("train_config", "expected null or an object of sections {model, data, optim, run}")
    if tc is not None and not isinstance((tc.get("run") or {}).get("bf16", False), bool):
        raise bad("train_config.run.bf16", f"expected true/false, got {tc['run']['bf16']!r}")
    if not isinstance(meta["model"], dict):
        raise bad("model", f"expected an object of model settings, got {meta['model']!r}")
    try:
        if meta["variant"] in BASELINE_VARIANTS:
            from msarnn.baselines.config import model_config_from_dict as baseline_model_config

            model_cfg = baseline_model_config(meta["model"], str(f))
        else:
            model_cfg = validate(TrainConfig(model=model_config_from_dict(meta["model"], str(f))), str(f)).model
    except ConfigError as e:
        raise CheckpointError(str(e)) from None
    if meta["variant"] != model_cfg.variant:
        raise bad("variant", f"{meta['variant']!r} differs from model.variant {model_cfg.variant!r}")
    if meta["image_size"] != [model_cfg.image_height, model_cfg.image_width]:
        raise bad("image_size", f"{meta['image_size']!r} differs from the model's [{model_cfg.image_height}, "
                                f"{model_cfg.image_width}] (model.image_height, model.image_width)")
    if meta["num_points"] != model_cfg.num_points or isinstance(meta["num_points"], bool):
        raise bad("num_points", f"{meta['num_points']!r} differs from model.num_points {model_cfg.num_points}")
    norm = meta["normalization"]
    if not isinstance(norm, dict) or norm.get("kind", "zscore") != "zscore":
        raise bad("normalization", 'expected an object {kind: "zscore", mean: [D numbers], std: [D numbers > 0]}')
    for key in ("mean", "std"):
        v = norm.get(key)
        if not isinstance(v, list) or not all(is_finite_number(x) for x in v):
            raise bad(f"normalization.{key}", f"expected a list of {model_cfg.motor_dim} finite numbers")
        if len(v) != model_cfg.motor_dim:
            raise bad(f"normalization.{key}", f"has {len(v)} values; the model has D = {model_cfg.motor_dim} (model.motor_dim)")
    try:
        normalizer = MotorNormalizer.from_dict(norm)
    except (ValueError, TypeError) as e:
        raise bad("normalization", str(e)) from None
    return model_cfg, normalizer


def load_checkpoint(path: str | Path, expect_variant: str | None = None) -> Checkpoint:
    """Read a checkpoint (folder, or a run folder's newest). `expect_variant` guards against mix-ups."""
    d = resolve_checkpoint_dir(path)
    meta, model_cfg, normalizer = read_meta(d)
    if expect_variant is not None and meta.get("variant") != expect_variant:
        raise CheckpointError(f"{d}: checkpoint is variant {meta.get('variant')!r} but variant {expect_variant!r} was requested")
    weights = d / MODEL_FILE
    if not weights.is_file():
        raise CheckpointError(f"{weights}: file not found (a checkpoint needs {MODEL_FILE} beside {META_FILE})")
    try:
        state = load_file(str(weights))
    except Exception as e:  # safetensors raises its own SafetensorError (not a ValueError) on a cut file
        raise CheckpointError(f"{weights}: unreadable or truncated weights file ({type(e).__name__}: {e})") from None
    bad = [k for k, v in state.items() if v.is_floating_point() and not bool(torch.isfinite(v).all())]
    if bad:
        raise CheckpointError(f"{weights}: tensor {bad[0]!r} holds NaN or inf values ({len(bad)} such tensors)")
    return Checkpoint(path=d, meta=meta, model_config=model_cfg, normalizer=normalizer, state_dict=state)


def load_weights(model: torch.nn.Module, ckpt: Checkpoint) -> None:
    """Load ckpt's weights into `model`; architecture mismatches raise CheckpointError naming both."""
    ckpt.check_model_config(model.config, "the model")
    _check_fit(ckpt.path, {k: tuple(v.shape) for k, v in model.state_dict().items()},
               {k: tuple(v.shape) for k, v in ckpt.state_dict.items()})
    model.load_state_dict(ckpt.state_dict)


def _check_fit(path: Path, own: dict[str, tuple], saved: dict[str, tuple]) -> None:
    missing = sorted(set(own) - set(saved))
    extra = sorted(set(saved) - set(own))
    shapes = [f"{k}: checkpoint {saved[k]} vs model {v}" for k, v in own.items() if k in saved and saved[k] != v]
    if missing or extra or shapes:
        raise CheckpointError(f"{path}: weights do not fit the model (missing {missing[:5]}, unexpected {extra[:5]}, "
                              f"shape mismatches {shapes[:5]})")


def resume_into(restored: "Checkpoint | None", model: torch.nn.Module, optimizer: torch.optim.Optimizer,
                log=print) -> int:
    """Load a restored checkpoint's weights and optimizer state into `model` / `optimizer` (nothing for
    None); returns the step training continues from (0 for a fresh run)."""
    if restored is None:
        return 0
    load_weights(model, restored)
    load_optimizer_state(restored.path, optimizer)
    log(f"resuming from {restored.path} (step {restored.step})")
    return restored.step


def load_extra(ckpt_dir: str | Path, name: str, module: torch.nn.Module) -> None:
    """Load an `extra` file of save_checkpoint into `module` (CheckpointError when absent or not fitting)."""
    path = Path(ckpt_dir) / name
    if not path.is_file():
        raise CheckpointError(f"{ckpt_dir}: no {name}; this checkpoint was written without it and cannot resume "
                              f"this run's training (start the stage again in a new run folder)")
    saved = load_file(str(path))
    own = module.state_dict()
    _check_fit(path, {k: tuple(v.shape) for k, v in own.items()}, {k: tuple(v.shape) for k, v in saved.items()})
    module.load_state_dict(saved)


def load_optimizer_state(ckpt_dir: str | Path, optimizer: torch.optim.Optimizer) -> None:
    """Restore Adam's state saved by save_checkpoint(optimizer=...)."""
    path = Path(ckpt_dir) / OPTIM_FILE
    if not path.is_file():
        raise CheckpointError(f"{ckpt_dir}: no {OPTIM_FILE}; this checkpoint holds weights only and cannot resume training")
    with safe_open(str(path), framework="pt") as f:
        groups = json.loads(f.metadata()["param_groups"])
        state: dict[int, dict] = {}
        for key in f.keys():
            _, idx, name = key.split("/", 2)
            state.setdefault(int(idx), {})[name] = f.get_tensor(key)
    current = optimizer.state_dict()["param_groups"]
    if [len(g["params"]) for g in groups] != [len(g["params"]) for g in current]:
        raise CheckpointError(f"{path}: optimizer parameter groups {[len(g['params']) for g in groups]} do not match "
                              f"the model's {[len(g['params']) for g in current]}")
    optimizer.load_state_dict({"state": state, "param_groups": groups})

"""What the checkpoint-on-demonstrations diagnostics (scripts/state_probe.py, point_precision.py,
motor_history.py) share: opening a checkpoint with demonstrations of its task, and printing their rows.

    opened = open_policy_on_data("state_probe", "checkpoints/open_microwave/msa", Path("data/om-square"))
    opened.paths, opened.ckpt_dir, opened.checkpoint, opened.policy
    print_rows(title, [("step", "step", "{}"), ("R²", "r2", "{:.2f}")], rows, json_path)

Every failure is one line naming the script and the cause (SystemExit), never a traceback.
"""
from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence


@dataclass
class OpenedPolicy:
    paths: list[Path]        # the dataset's episode files, in order
    ckpt_dir: Path
    checkpoint: Any          # msarnn.checkpoint.Checkpoint
    policy: Any              # msarnn.policy.MSARNNPolicy (no warm-up step)


def open_policy_on_data(script: str, policy: str | Path, data: Path, why: str = "pass demonstrations of its task"
                        ) -> OpenedPolicy:
    """The checkpoint `policy` and the episode files of `data`, after checking `data` holds the checkpoint's task;
    exits with `script: <cause>` otherwise (`why` ends the wrong-task line)."""
    from dataio.dataset import DatasetError, list_episodes
    from msarnn.checkpoint import CheckpointError, load_checkpoint, resolve_checkpoint_dir, task_mismatch
    from msarnn.policy import MSARNNPolicy

    try:
        paths = list_episodes(data)
        ckpt_dir = resolve_checkpoint_dir(policy)
        ck = load_checkpoint(ckpt_dir)
        opened = MSARNNPolicy.from_checkpoint(ckpt_dir, warmup=False)
        wrong = task_mismatch(ck.meta, ckpt_dir, data)
    except (DatasetError, CheckpointError) as e:
        sys.exit(f"{script}: {e}")
    if wrong is not None:
        sys.exit(f"{script}: {wrong}: {why}")
    return OpenedPolicy(list(paths), Path(ckpt_dir), ck, opened)


def print_rows(title: str, columns: Sequence[tuple[str, str, str]], rows: Sequence[dict], json_path: Path | None) -> None:
    """`title`, then a Markdown table of `rows` with `columns` (header, key, format); the rows also as JSON at
    `json_path` (written atomically) when given."""
    print(title)
    print("| " + " | ".join(c[0] for c in columns) + " |")
    print("|" + "---|" * len(columns))
    for r in rows:
        print("| " + " | ".join(fmt.format(r[key]) for _, key, fmt in columns) + " |")
    if json_path is not None:
        from dataio.atomic import atomic_write_text

        json_path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(json_path, json.dumps(list(rows), indent=1))

"""The paper's success rates (shared/paper: Tables II and III), to set beside a report's cells.

    paper_stages("take_kettle", "nominal", "msa")         # {"grasp": 0.96, "lift": 0.92}
    paper_stages("take_kettle", "low_light", "act_ap")    # {"lift": 0.10}: Table III gives the final stage only
    paper_stages("take_kettle", "nominal", "expert")      # None: not in the paper

Keys are this project's names: tasks and conditions as in scenarios/ (`nominal` is the paper's "No
Disturbance"), policies as the sweep files name them (`msa` = MSARNN (Ours), `sa` = MSARNN with
single-stage SA, `mono` = monocular MSARNN, `act`, `act_ap` = ACT + attention points from MSARNN,
`dp`, `pi0`, `smolvla`). Rates are fractions 0..1, as in studies.report.
"""
from __future__ import annotations

STAGES = {"place_coffee": ("coarse", "precise"), "open_microwave": ("insert", "pull"),
          "take_kettle": ("grasp", "lift"), "retrieve_clothing": ("grasp", "take")}
TASKS = tuple(STAGES)

#: Table II ("Motion Success Rates for Different Models"), no disturbance, 50 trials per task:
#: per policy, per task in TASKS order, (first stage %, final stage %).
TABLE2 = {
    "act": ((62, 48), (88, 74), (22, 6), (58, 56)),
    "dp": ((46, 42), (22, 14), (52, 4), (60, 54)),
    "pi0": ((40, 16), (32, 24), (0, 0), (76, 76)),
    "smolvla": ((22, 18), (0, 0), (0, 0), (32, 32)),
    "sa": ((22, 8), (44, 44), (76, 70), (28, 28)),
    "mono": ((40, 18), (70, 70), (0, 0), (48, 44)),
    "msa": ((90, 72), (98, 98), (96, 92), (84, 78)),
}

#: Table III ("Motion Success Rates Across Visual Disturbance Conditions"): final-stage k per task
#: (TASKS order) and condition (CONDITIONS order); n = 50 without disturbance, 30 with one.
CONDITIONS = ("nominal", "visual_distractor", "low_light", "unseen_background")
TRIALS = (50, 30, 30, 30)
TABLE3 = {
    "act": ((24, 8, 0, 2), (37, 2, 8, 1), (3, 0, 2, 2), (28, 5, 15, 2)),
    "act_ap": ((20, 11, 6, 4), (38, 22, 12, 23), (2, 1, 3, 1), (39, 10, 22, 8)),
    "msa": ((36, 20, 11, 12), (49, 30, 26, 28), (46, 29, 29, 13), (39, 24, 21, 17)),
}


def paper_stages(task: str, condition: str, policy: str) -> dict[str, float] | None:
    """The paper's rate per stage of this cell ({stage: 0..1}, the stages it reports), or None."""
    if task not in STAGES:
        return None
    t = TASKS.index(task)
    out: dict[str, float] = {}
    if condition == "nominal" and policy in TABLE2:
        out = {s: pct / 100 for s, pct in zip(STAGES[task], TABLE2[policy][t])}
    if condition in CONDITIONS and policy in TABLE3:
        c = CONDITIONS.index(condition)
        out[STAGES[task][-1]] = TABLE3[policy][t][c] / TRIALS[c]
    return out or None

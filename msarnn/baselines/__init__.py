"""The paper's baselines in the same harness as MSARNN (issue 12): ACT, ACT+AP and Diffusion Policy.

    msarnn train --data /work/main/data/v2/take_kettle --out runs/tk-act --variant act
    msarnn train --data ... --out runs/tk-act-ap --variant act_ap     # needs a trained MSA checkpoint
    msarnn train --data ... --out runs/tk-dp --variant dp

One concept per module:
    config.py     typed configs (model per baseline, data, optim, run) with validation, two recipes
    resnet.py     the ResNet-18 image backbone (BatchNorm or GroupNorm) and spatial softmax
    act.py        ACT: CVAE encoder + transformer encoder/decoder predicting a chunk of K targets
    unet1d.py     the conditional 1-D U-Net of Diffusion Policy (FiLM conditioning)
    diffusion.py  the DDPM noise schedule (training) and DDIM sampling (run time)
    dp.py         Diffusion Policy: observation encoder + U-Net + schedule
    data.py       episodes → (observation, chunk of future targets, padding mask) samples
    train.py      the training loop shared by the three (checkpoints in msarnn.checkpoint's format)
    policy.py     the online policies: ACT with temporal ensembling, DP with DDIM and an action queue

Written natively in torch from the published descriptions (ACT: Zhao et al. 2023 and LeRobot's
defaults; DP: Chi et al. 2023), no pretrained weights. Sizes reduced for this CPU are listed in
config.py and in every model card. They are a policy kind of the runner's registry (studies.policies, via
msarnn/baselines/policy_kind.py), so `msarnn eval` / `sweep` load them from a checkpoint path like MSARNN.
"""

BASELINE_VARIANTS = ("act", "act_ap", "dp")


def build_model(cfg):
    """ACTConfig → ACT, DPConfig → DiffusionPolicyModel (random weights, train mode)."""
    if cfg.variant == "dp":
        from msarnn.baselines.dp import DiffusionPolicyModel

        return DiffusionPolicyModel(cfg)
    from msarnn.baselines.act import ACT

    return ACT(cfg)

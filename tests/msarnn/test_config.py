import pytest

from msarnn.config import ConfigError, TrainConfig, cpu_recipe, load_toml, paper_recipe, resolve_config, validate
from msarnn.config_io import config_to_dict, config_to_toml, save_config_toml, train_config_from_dict


def test_paper_recipe_is_table_one():
    cfg = paper_recipe()
    assert (cfg.optim.lr, cfg.optim.weight_decay, cfg.optim.batch_size, cfg.optim.steps) == (1e-4, 1e-5, 4, 50_000)
    assert (cfg.model.image_height, cfg.model.image_width, cfg.model.num_points) == (128, 256, 6)
    assert cfg.model.temperature == 0.001 and cfg.data.window == 0
    validate(cfg)
    validate(cpu_recipe())


def test_unknown_key_names_the_file_the_key_and_the_allowed_keys(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text('recipe = "cpu"\n[optim]\nlr = 1e-3\nlearning_rate = 0.1\n')
    with pytest.raises(ConfigError) as e:
        resolve_config(config_file=f)
    msg = str(e.value)
    assert str(f) in msg and "'learning_rate'" in msg and "allowed keys" in msg and "'lr'" in msg


def test_unknown_section_and_wrong_type_are_errors(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text("[optimizer]\nlr = 1\n")
    with pytest.raises(ConfigError, match="unknown key 'optimizer'.*allowed top-level keys"):
        resolve_config(config_file=f)
    f.write_text('[optim]\nsteps = "many"\n')
    with pytest.raises(ConfigError, match=r"\[optim\]\.steps: expected an integer"):
        resolve_config(config_file=f)
    f.write_text('[model]\nvariant = "stereo"\n')
    with pytest.raises(ConfigError, match="variant 'stereo' not in"):
        resolve_config(config_file=f)


def test_order_is_recipe_then_file_then_overrides(tmp_path):
    f = tmp_path / "c.toml"
    f.write_text('recipe = "cpu"\n[optim]\nsteps = 77\nlr = 0.002\n[model]\nchannels = [8, 8, 8]\n')
    cfg = resolve_config(config_file=f, overrides={"optim.steps": 5, "model.variant": "sa"})
    assert cfg.recipe == "cpu" and cfg.model.image_height == cpu_recipe().model.image_height
    assert cfg.optim.lr == 0.002 and cfg.optim.steps == 5 and cfg.model.variant == "sa"
    assert cfg.model.channels == (8, 8, 8)
    assert resolve_config("paper", f).recipe == "paper"  # the CLI recipe wins over the file's


def test_saved_toml_loads_back_to_the_same_config(tmp_path):
    cfg = resolve_config("cpu", overrides={"model.variant": "mono", "run.seed": 9})
    save_config_toml(cfg, tmp_path / "config.toml")
    again = resolve_config(config_file=tmp_path / "config.toml")
    assert again == cfg
    assert load_toml(tmp_path / "config.toml")["model"]["variant"] == "mono"
    assert "[optim]" in config_to_toml(TrainConfig())
    assert config_to_dict(cfg)["model"]["channels"] == list(cfg.model.channels)


def test_shipped_config_files_resolve():
    from pathlib import Path

    root = Path(__file__).resolve().parents[2] / "configs"
    for name, recipe in (("train_paper.toml", paper_recipe()), ("train_cpu.toml", cpu_recipe())):
        assert resolve_config(config_file=root / name) == recipe


def test_the_look_config_reproduces_the_shipped_checkpoints_training_config():
    """configs/train_cpu_look.toml is what every shipped MSARNN checkpoint was trained
    with (the ablations with their --variant), or its float32 twin configs/study/look_fp32.toml (the
    take_kettle ablations of 2026-12-22, on an AVX2-only CPU), or that twin trained towards the commands
    (configs/study/command_fp32.toml, retrieve_clothing's msa since 2026-12-24, open_microwave's since 2026-12-25);
    it must stay equal to what their checkpoint.json recorded, but for the run's seed. The baselines (act, act_ap, dp) have their own recipes (msarnn.baselines.config)."""
    import json
    from pathlib import Path

    from msarnn.config import VARIANTS
    root = Path(__file__).resolve().parents[2]
    shipped = sorted(p for p in (root / "checkpoints").glob("*/*/checkpoint.json") if p.parent.name in VARIANTS)
    assert len(shipped) >= 4
    for path in shipped:
        # fields added after a checkpoint was trained read as their defaults (what loading it does)
        meta = json.loads(path.read_text())
        recorded = config_to_dict(train_config_from_dict(meta["train_config"], str(path)))
        from msarnn.train import RESUMABLE_CHANGES
        candidates = []
        for recipe in ("train_cpu_look.toml", "study/look_fp32.toml", "study/command_fp32.toml"):
            resolved = config_to_dict(resolve_config("cpu", root / "configs" / recipe,
                                                     {"model.variant": recorded["model"]["variant"]}))
            if meta["step"] <= recorded["optim"]["steps"]:  # a stage-1 checkpoint: no stage 2 was part of it
                resolved.pop("stage2"), recorded.pop("stage2", None)
            # bookkeeping that a resume may change and that does not change the model (msarnn.train.RESUMABLE_CHANGES)
            # and the run's seed: a draw of the recipe, recorded on the model card (open_microwave's msa is seed 1)
            for dotted in (RESUMABLE_CHANGES - {"optim.steps", "stage2.steps"}) | {"run.seed"}:
                sec, key = dotted.split(".")
                for cfg in (resolved, recorded):
                    cfg.get(sec, {}).pop(key, None)
            candidates.append(resolved)
        assert recorded in candidates, path


@pytest.mark.parametrize("model, optim, words", [
    ({}, {"chunk_weight": 1.0}, "needs a chunk head"),
    ({"chunk_horizon": -1}, {}, "chunk_horizon must be ≥ 0"),
    ({"chunk_horizon": 60}, {"chunk_weight": 1.0}, "shorter than [data] window = 50"),
])
def test_the_chunk_head_and_its_weight_come_together(model, optim, words):
    with pytest.raises(ConfigError, match=__import__("re").escape(words)):
        resolve_config("cpu", None, {**{f"model.{k}": v for k, v in model.items()},
                                     **{f"optim.{k}": v for k, v in optim.items()}})


def test_every_shipped_msarnn_config_file_loads_and_validates():
    """configs/train_*.toml and configs/study/*.toml (the baselines' own recipes apart) are the commands the
    docs quote: each must still load, with no unknown key, and pass validation."""
    from pathlib import Path

    from msarnn.config import load_toml, resolve_config
    root = Path(__file__).resolve().parents[2] / "configs"
    files = sorted([*root.glob("train_*.toml"), *root.glob("study/*.toml")])
    checked = 0
    for path in files:
        if load_toml(path).get("variant") in ("act", "act_ap", "dp"):
            continue
        resolve_config(config_file=path, default_recipe="cpu")
        checked += 1
    assert checked >= 20

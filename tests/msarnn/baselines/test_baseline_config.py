import pytest

from msarnn.baselines.config import (ACTConfig, DPConfig, baseline_config_from_dict, baseline_recipe, config_to_toml,
                                     model_config_from_dict, resolve_baseline_config)
from msarnn.config import ConfigError
from msarnn.config_io import config_to_dict


@pytest.mark.parametrize("variant", ["act", "act_ap", "dp"])
def test_recipes_are_valid_and_round_trip_through_toml(variant, tmp_path):
    cfg = baseline_recipe(variant)
    path = tmp_path / "c.toml"
    path.write_text(config_to_toml(cfg))
    again = resolve_baseline_config(variant, path)
    assert config_to_dict(again) == config_to_dict(cfg)
    assert baseline_config_from_dict(config_to_dict(cfg)) == cfg


def test_published_defaults_that_were_kept():
    act, dp = ACTConfig(), DPConfig()
    assert (act.chunk_size, act.latent_dim, act.kl_weight, act.n_encoder_layers, act.temporal_ensemble_k) == (100, 32, 10.0, 4, 0.01)
    assert (dp.n_obs_steps, dp.horizon, dp.n_action_steps, dp.num_train_timesteps) == (2, 16, 8, 100)


@pytest.mark.parametrize("text, message", [
    ("[model]\nchunk_sise = 10\n", "unknown key 'chunk_sise'"),
    ("[optim]\nlr = 'fast'\n", "expected a number"),
    ("[modle]\n", "unknown key 'modle'"),
    ("[model]\nd_model = 100\nn_heads = 8\n", "divisible by n_heads"),
    ("[model]\nchunk_size = 0\n", "chunk_size must be in 1..1000"),
    ("[data]\nmsa_checkpoint = 'x'\n", "msa_checkpoint is for act_ap only"),
])
def test_bad_act_configs_name_the_file_and_key(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=message) as e:
        resolve_baseline_config("act", path)
    assert "bad.toml" in str(e.value) or "command line" in str(e.value)


@pytest.mark.parametrize("changes, message", [
    ({"model.horizon": 15}, "divisible by 2"),
    ({"model.n_action_steps": 16}, "n_action_steps must be in 1..horizon - n_obs_steps \\+ 1 = 15"),
    ({"model.num_inference_steps": 101}, "num_inference_steps"),
    ({"model.down_dims": [30, 60]}, "divisible by n_groups"),
    ({"model.kernel_size": 4}, "kernel_size must be odd"),
])
def test_bad_dp_values_are_refused(changes, message):
    with pytest.raises(ConfigError, match=message):
        resolve_baseline_config("dp", overrides=changes)


def test_variant_in_file_must_agree_with_the_command_line(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text('variant = "dp"\n')
    assert resolve_baseline_config(None, path).model.variant == "dp"
    with pytest.raises(ConfigError, match="variant 'dp' but --variant 'act'"):
        resolve_baseline_config("act", path)


def test_a_checkpoints_model_description_picks_its_class():
    assert isinstance(model_config_from_dict(config_to_dict(DPConfig())), DPConfig)
    with pytest.raises(ConfigError, match="variant 'msa' not in"):
        model_config_from_dict({"variant": "msa"})
    with pytest.raises(ConfigError, match="unknown key 'horizon'"):
        model_config_from_dict({"variant": "act", "horizon": 3})

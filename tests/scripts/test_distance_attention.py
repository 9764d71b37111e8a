"""scripts/distance_attention.py: the step a drive brakes at, and its refusal of an empty call."""
import numpy as np
import pytest
from script_module import load_script


def test_the_braking_step_is_the_last_one_at_over_half_the_cruise_speed():
    da = load_script("distance_attention")
    v = np.r_[np.zeros(3), np.linspace(0, 0.012, 8), np.full(40, 0.012), np.linspace(0.012, 0, 8), np.zeros(20)]
    x = np.r_[0.0, np.cumsum(v)]
    t = da.brake_step(x)
    assert v[t - 1] > 0.006 and v[t] <= 0.006           # the step after the last one above half the cruise
    assert da.brake_step(np.zeros(30)) is None and da.brake_step(np.linspace(0, 0.02, 30)) is None   # never drives


def test_no_folders_is_a_one_line_error(capsys, monkeypatch):
    da = load_script("distance_attention")
    monkeypatch.setattr("sys.argv", ["distance_attention.py"])
    with pytest.raises(SystemExit):
        da.main()
    assert "give evaluation folders and/or --data" in capsys.readouterr().err

"""scripts/drive_focus.py: the depth behind a zoom's scale, the twin's focus, and its refusals."""
import numpy as np
import pytest
from script_module import load_script


def test_the_depth_along_the_drive_is_recovered_from_keypoints_shrunk_about_the_focus():
    df = load_script("drive_focus")
    focus = np.array([-0.34, 0.5])
    near = np.array([[0.42, 0.52], [0.45, 0.30], [0.38, 0.71]])
    for depth, delta in ((1.6, 1.0), (0.8, 0.5)):
        far = focus + depth / (depth + delta) * (near - focus)
        assert df.fit_depth(near, far, focus, delta) == pytest.approx(depth, rel=1e-9)


def test_the_focus_is_printed_for_the_config_and_bad_arguments_are_refused(capsys, tmp_path):
    df = load_script("drive_focus")
    assert df.main([]) == 0
    out = capsys.readouterr().out
    assert "zoom_focus = [-0.339, 0.500]" in out
    with pytest.raises(SystemExit):
        df.main(["--task", "retrieve_clothing", "--near", "0.5", "--distances", "0.4"])
    assert "must all be greater than --near" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        df.main(["--self-mask", str(tmp_path)])
    assert "no episode_*.npz" in capsys.readouterr().err

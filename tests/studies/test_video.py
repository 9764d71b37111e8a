"""Video frames: one size for every frame, and a legend strip that shows each mark in its own colour."""
import numpy as np

from studies.video import LEGEND_H, SCALE, compose_frame


def test_every_frame_has_the_legend_of_its_marks_and_one_size():
    eye = np.full((128, 256, 3), 90, np.uint8)  # the twin's eye size
    plain = compose_frame(eye, eye)
    marked = compose_frame(eye, eye, {"grasp": True}, step=3, points={"left": np.array([[0.5, 0.5]])},
                           predicted={"right": np.array([[0.5, 0.5]])}, title="take_kettle")
    assert plain.shape == marked.shape == (SCALE * 128 + 22 + LEGEND_H, 2 * SCALE * 256 + 4, 3)
    legend = plain[-LEGEND_H:].reshape(-1, 3).astype(int)
    for colour in ((255, 30, 30), (40, 90, 255), (0, 200, 0), (60, 220, 60)):  # P_t, P̂_t+1, channel, stage yes
        assert (np.abs(legend - colour).sum(axis=1) < 60).any(), colour
    assert np.array_equal(plain[-LEGEND_H:], marked[-LEGEND_H:])  # the legend does not depend on the frame

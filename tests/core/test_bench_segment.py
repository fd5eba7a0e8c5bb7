"""The segmentation benchmark's structure measures (bench.segment)."""

from __future__ import annotations

import numpy as np

from garment_studio.bench.segment import panel_graph


def test_seams_leave_out_a_touch_at_a_junction():
    # Faces 0-1 and 1-2 share long edges, 0-2 one short edge (panels meeting at a corner).
    labels = np.array([0, 1, 2])
    pairs = np.array([[0, 1], [1, 2], [0, 2]])
    length = np.array([1.0, 1.0, 0.05])
    assert panel_graph(labels, pairs)[1] == {(0, 1), (1, 2), (0, 2)}
    panels, seams = panel_graph(labels, pairs, length, min_length=0.1)
    assert panels == {0, 1, 2} and seams == {(0, 1), (1, 2)}
    # Several short edges between the same two panels add up to a seam.
    more = np.r_[pairs, [[0, 2], [0, 2]]]
    assert (0, 2) in panel_graph(labels, more, np.r_[length, 0.05, 0.05], min_length=0.1)[1]

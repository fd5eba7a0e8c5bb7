"""The grain check against a true pattern: our warp (+v) against the truth's +y."""

from __future__ import annotations

import numpy as np
import pytest

from garment_studio.flatten import metrics


def _rotate(X, deg):
    th = np.radians(deg)
    R = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    return X @ R.T


@pytest.mark.parametrize(
    ("deg", "mirror", "expected"), [(0, False, 0), (30, False, 30), (180, False, 0), (25, True, 25)]
)
def test_truth_deviation_reports_the_grain_angle(deg, mirror, expected):
    rng = np.random.default_rng(3)
    truth = rng.random((40, 2)) * [300.0, 800.0]
    ours = _rotate(truth * ([-1.0, 1.0] if mirror else 1.0), deg) + [40.0, -7.0]
    dev = metrics.truth_deviation(ours, truth)
    assert dev["rms_mm"] < 1e-9
    assert dev["grain_deg"] == pytest.approx(expected, abs=1e-6)

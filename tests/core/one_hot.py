"""A confident data term from labels, for the segmentation steps' tests."""

from __future__ import annotations

import numpy as np

from garment_studio.pattern.labels import canonical_labels

N_CLASSES = len(canonical_labels())


def one_hot(labels: np.ndarray) -> np.ndarray:
    """(m, C) probabilities: nearly all on each face's label (the rest 1e-3 a class, so a
    cut can still move it), over the canonical classes."""
    prob = np.full((len(labels), N_CLASSES), 1e-3)
    prob[np.arange(len(labels)), labels] = 1.0
    return prob / prob.sum(axis=1, keepdims=True)

import os
from pathlib import Path

import pytest

# Keep torch and BLAS to one thread: two threads on a loaded 2-core machine run slower than one.
os.environ.setdefault("OMP_NUM_THREADS", "1")

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ROOT / "resources" / "samples"


@pytest.fixture(scope="session")
def demo_paths():
    """Paths of the bundled demo garment (shirt_mean): mesh, labels, spec, true pattern."""
    folder = SAMPLES / "shirt_mean"
    return {
        "mesh": folder / "shirt_mean_sim.obj",
        "labels": folder / "shirt_mean_face_panels.txt",
        "spec": folder / "shirt_mean_specification.json",
        "corners": folder / "shirt_mean_pattern_corners_cm.npy",
    }


@pytest.fixture(scope="session")
def demo_garment(demo_paths):
    from garment_studio.mesh import read_mesh

    return read_mesh(demo_paths["mesh"], labels=demo_paths["labels"])


@pytest.fixture(scope="session")
def small_sample():
    """The small bundled skirt (about 2k faces) with its labels."""
    from garment_studio.mesh import read_mesh

    folder = SAMPLES / "skirt_2002_001"
    return read_mesh(folder / "skirt_2002_001_sim.obj", labels=folder / "skirt_2002_001_face_panels.txt")


@pytest.fixture(scope="session")
def tiered_tube():
    """``make(front, back) -> (garment, face pairs, labels, y)``: a tube skirt 60 high with
    a waistband above 55, labelled with the canonical classes, each side's skirt
    ``"level"`` (all level 0, hung from the waistband), ``"tiers"`` (base above a tier
    seam rising from 32 to 48 across the body, level 0 below) or ``"middle"`` (level 0 but
    for a base above 40 in the middle third, as the shipped model labelled
    skirt_2003_002's back).  ``make.prob(labels)`` is a data term: 0.9 on each face's
    label, the rest spread.  ``gathered_below``: the tube ripples (a gathered level) up to
    that height."""
    import numpy as np

    from garment_studio.mesh.procedural import tube_garment
    from garment_studio.pattern.labels import canonical_labels
    from garment_studio.segment.features import face_pairs

    classes = canonical_labels()
    index = {c: i for i, c in enumerate(classes)}

    def make(front: str, back: str, gathered_below: float | None = None):
        garment = tube_garment()
        if gathered_below is not None:
            # A gathered level below a tier seam: the cloth ripples in and out round the tube.
            v = garment.vertices.copy()
            theta = np.arctan2(v[:, 0], v[:, 2])
            ripple = np.where(v[:, 1] <= gathered_below, 1.0 + 0.1 * np.sin(12 * theta), 1.0)
            v[:, [0, 2]] *= ripple[:, None]
            garment = garment.replace(vertices=v)
        x, y = garment.vertices[garment.faces].mean(axis=1)[:, :2].T
        labels = np.empty(garment.n_faces, dtype=np.int64)
        for k, (side, how) in enumerate((("front", front), ("back", back))):
            on = np.asarray(garment.labels) == k
            labels[on] = index[f"skirt_{side}_0"]
            if how == "tiers":
                labels[on & (y > 40 + 0.5 * x)] = index[f"skirt_{side}"]
            elif how == "middle":
                labels[on & (y > 40) & (np.abs(x) < 5)] = index[f"skirt_{side}"]
            labels[on & (y > 55)] = index[f"waistband_{side}"]
        return garment, face_pairs(garment), labels, y

    def prob(labels):
        out = np.full((len(labels), len(classes)), 0.1 / len(classes))
        out[np.arange(len(labels)), labels] += 0.9
        return out

    make.prob = prob
    return make

"""Panels that no template sews together do not share a boundary.

The graph cut's boundary cost is the same between any two panels (Potts), so where
four panels meet (a trouser crotch, an armpit, a skirt's side seam at a tier seam) or
a network's piece runs past its neighbour, it leaves boundaries between panels no
garment has sewn together: shirt_mean's right front sleeve along the back bodice at
the armpit, the godet dress dress_1001_001's front godets along the back skirt.  The
built-in templates' seams say which panels meet (:func:`boundary_costs`); where the
labels have a boundary between two that do not, the cut runs again near it with such
a boundary costing UNSEWN_COST times as much (:func:`settle_unsewn`).  On the
held-out test garments: dress_1001_001 98.22 -> 99.14 % (its patch stitching graph
now the true one), shirt_mean 98.21 -> 98.31 (its seams the true ones), skirt_2003_002
96.32 -> 96.50; the other test garments and, with a leave-one-design-out run's fold
networks, the 21 others move by less than 0.3 points (mean 87.38 -> 87.41 %).
"""

from __future__ import annotations

import re
from functools import lru_cache

import numpy as np

# Numbered panels (gores, godets, a tiered skirt's levels) are one family: a template
# shows some of them, a design may have more.
NUMBERED = re.compile(r"(skirt_panel|skirt_insert_front|skirt_insert_back|skirt_front|skirt_back)_\d+$")
# A flare (``*_cuff_skirt_*``) is cut wider than the leg or sleeve above it, so its
# side seams need not meet the leg's: pants_1002_001's front flares meet the back legs
# for 2 % of the garment's diagonal, though no template sews them.
FLARE = re.compile(r"(pants|sleeve)_cuff_skirt_(left|right)_(front|back)$")
LIMB = re.compile(r"(pants|sleeve)_(front|back)_(left|right)$")
# A boundary between panels no template sews costs this many times one between sewn
# ones: 2 is the most that keeps the boundary cost a metric (a third panel sewn to
# both costs 1 + 1 between them), which alpha-expansion needs for exact moves.
UNSEWN_COST = 2.0
# The cut runs again within this many face rings of such a boundary (rings of a mesh
# no finer than segment.graphcut.REFERENCE_FACES); the rest keeps its labels, which
# earlier steps placed on other evidence (a tier seam where the gathers stop).
REACH_RINGS = 8
# ... and its labels are taken unless a panel loses more than this share of its area:
# the cost says two panels should not meet, not which of them is wrong, and a narrow
# band gives way cheapest (a fold model's skirt_2002_001: a quarter of the back
# waistband went to the skirt under it where the skirt front had run past the side).
MAX_LOSS = 0.1


def family(label: str) -> str:
    """The label, or its family for a numbered panel (``skirt_panel_*``)."""
    m = NUMBERED.match(label)
    return f"{m.group(1)}_*" if m else label


def _flare_of_limb(a: str, b: str) -> bool:
    for flare, limb in ((a, b), (b, a)):
        f, lm = FLARE.match(flare), LIMB.match(limb)
        if f and lm and f.group(1) == lm.group(1) and f.group(2) == lm.group(3):
            return True
    return False


@lru_cache(maxsize=1)
def _sewn() -> tuple[frozenset, frozenset]:
    from garment_studio.pattern.template import builtin_templates

    sewn, known = set(), set()
    for template in builtin_templates():
        label = {p.id: p.label for p in template.panels}
        known |= {family(lab) for lab in label.values()}
        sewn |= {frozenset((family(label[s.a[0]]), family(label[s.b[0]]))) for s in template.seams}
    return frozenset(sewn), frozenset(known)


@lru_cache(maxsize=4)
def boundary_costs(classes: tuple[str, ...]) -> np.ndarray:
    """(C, C) what a boundary between two classes costs: 0 within one, 1 where a
    built-in template sews them or their families (or either is in none, or one is a
    flare of the other's limb), UNSEWN_COST otherwise.  Read-only (cached per class
    tuple: every segmentation asks for its model's)."""
    sewn, known = _sewn()
    fam = [family(c) for c in classes]
    out = 1.0 - np.eye(len(classes))
    for i, a in enumerate(fam):
        for j, b in enumerate(fam):
            if (
                i != j
                and a in known
                and b in known
                and frozenset((a, b)) not in sewn
                and not _flare_of_limb(classes[i], classes[j])
            ):
                out[i, j] = UNSEWN_COST
    out.setflags(write=False)
    return out


def settle_unsewn(prob, labels, classes, allowed, graph) -> tuple[np.ndarray, list[str]]:
    """``(labels, notes)``: the graph cut run again on the data term ``prob`` within
    REACH_RINGS of the labels' boundaries between panels no template sews, with
    :func:`boundary_costs` (unless a panel loses MAX_LOSS of its area); the labels as
    they were where they have none.  A note names the pairs still meeting."""
    from garment_studio.segment.graphcut import faces_near, ring_scale
    from garment_studio.segment.infer import network_cut

    costs = boundary_costs(tuple(classes))
    a, b = graph.pairs[:, 0], graph.pairs[:, 1]
    unsewn = costs[labels[a], labels[b]] > 1.0
    if not unsewn.any():
        return labels, []
    near = faces_near(graph.pairs[unsewn], graph.pairs, len(labels), round(REACH_RINGS * ring_scale(graph.area)))
    # Classes a step added (godets, gores past the template's count) may grow too.
    allowed = np.union1d(np.asarray(allowed, dtype=np.int64), np.unique(labels))
    settled = network_cut(prob, graph, allowed, label_cost=costs, within=near, start=labels)
    before = np.bincount(labels, graph.area, len(classes))
    after = np.bincount(settled, graph.area, len(classes))
    # Nothing moves away from the unsewn boundaries: a piece the cut cut off elsewhere
    # (which making every label one piece then gave away) means the cut is not taken.
    if np.any(after < (1.0 - MAX_LOSS) * before) or np.any(settled[~near] != labels[~near]):
        settled = labels
    left = costs[settled[a], settled[b]] > 1.0
    if not left.any():
        return settled, []
    pairs = np.unique(np.sort(np.stack([settled[a[left]], settled[b[left]]], axis=1), axis=1), axis=0)
    named = ", ".join(f"the {classes[i]} and the {classes[j]}".replace("_", " ") for i, j in pairs[:3])
    more = f" and {len(pairs) - 3} more" if len(pairs) > 3 else ""
    return settled, [f"panels that no template sews together meet: {named}{more}"]

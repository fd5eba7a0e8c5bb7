"""A skirt's pieces as GarmentCode cuts them: levels hang from the base, and gores and
front and back pieces do not mix.

A tiered skirt is a base piece on each side (``skirt_front``, ``skirt_back``) sewn
to the waistband or the bodice, and levels below it (``skirt_front_0``,
``skirt_front_1``, ...), each sewn to the hem of the one above.  The corpus has two
tiered designs, one with a short base over a long level and one with a long base
over a short level, and the shipped model, trained on the first, gives the
second's whole front to the level: a level hanging from the waistband with no base
above it, which no tiered skirt has.  Where the labels hang a side's levels from
the top (waistband or bodice) more than its base, the side's levels move up one:
the base takes level 0's probability, level k level k+1's, and the graph cut runs
again (:func:`hang_levels`).  The tier seam between them is usually gathered and
shows no seam line, so where it lies stays the network's; a level left on one side
only then goes through segment.halves like a band's lone half, and joins the piece
it hangs from when dropped.

A skirt is either gored (``skirt_panel_<k>``, counted on the seam lines by
segment.gores) or cut as a front and a back (with or without levels), never both.
A network unsure of the design leaves islands of gores in a front and back skirt
(a fold model gave a quarter of skirt_2002_001 to six gores); where the front and
back pieces hold more of the skirt than the gores, the gores' probability goes to
the front or the back base, by the side of the skirt's front/back mid-plane the face
lies on, and the graph cut runs again (:func:`one_family`).
"""

from __future__ import annotations

import re

import numpy as np

LEVEL_CLASS = re.compile(r"skirt_(front|back)_(\d+)$")
FRONT_BACK_CLASS = re.compile(r"skirt_(front|back)(_\d+)?$")
GORE_CLASS = re.compile(r"skirt_panel_\d+$")
# The pieces a skirt's base hangs from.
TOP_CLASS = re.compile(r"(waistband|torso)")


def level_parent(name: str) -> str | None:
    """The piece a skirt level hangs from (``skirt_front_1`` -> ``skirt_front_0`` ->
    ``skirt_front``), or None for other classes."""
    m = LEVEL_CLASS.match(name)
    if m is None:
        return None
    side, k = m.group(1), int(m.group(2))
    return f"skirt_{side}" if k == 0 else f"skirt_{side}_{k - 1}"


def _contact(labels, graph, ours, theirs) -> float:
    """Length of the boundary between the faces labelled ``ours`` and ``theirs`` (class index arrays)."""
    a, b = labels[graph.pairs[:, 0]], labels[graph.pairs[:, 1]]
    touch = (np.isin(a, ours) & np.isin(b, theirs)) | (np.isin(b, ours) & np.isin(a, theirs))
    return float(graph.pair_length[touch].sum())


def hung_from_top(labels, classes, cut_graph, allowed) -> dict[int, list[int]]:
    """For each side whose levels touch the top pieces along more of their boundary than its
    base does: ``{base: [level 0, level 1, ...]}`` (class indices, the levels in order).
    Only sides whose base is allowed (``allowed``: class indices) and present in
    ``classes`` count; none where the labels have no level or no top piece."""
    index = {c: i for i, c in enumerate(classes)}
    present = set(np.unique(labels).tolist())
    top = [i for i, c in enumerate(classes) if TOP_CLASS.search(c) and i in present]
    allowed = set(np.asarray(allowed, dtype=np.int64).tolist())
    out = {}
    for side in ("front", "back"):
        base = index.get(f"skirt_{side}", -1)
        levels = sorted(
            (int(m.group(2)), i) for i, c in enumerate(classes) if (m := LEVEL_CLASS.match(c)) and m.group(1) == side
        )
        levels = [i for _, i in levels]
        if base not in allowed or not top or not present & set(levels):
            continue
        if _contact(labels, cut_graph, levels, top) > _contact(labels, cut_graph, [base], top):
            out[base] = levels
    return out


def hang_levels(prob, labels, classes, allowed, cut_graph, cut):
    """``(prob, labels, notes)`` with each side's levels moved up one where they hang from
    the top (:func:`hung_from_top`), and the graph cut ``cut(prob, allowed)`` run again."""
    from garment_studio.pattern.labels import display_name

    sides = hung_from_top(labels, classes, cut_graph, allowed)
    if not sides:
        return prob, labels, []
    prob = np.array(prob, dtype=np.float64, copy=True)
    notes = []
    for base, levels in sides.items():
        prob[:, base] += prob[:, levels[0]]
        prob[:, levels[:-1]] = prob[:, levels[1:]]
        prob[:, levels[-1]] = 0.0
        notes.append(
            f"the {display_name(classes[levels[0]])} hung from the top with no {display_name(classes[base])} "
            f"above it: the levels moved up one"
        )
    return prob, cut(prob, allowed), notes


def mixes_families(labels, classes) -> bool:
    """Whether ``labels`` hold both gores and a skirt's front or back pieces."""
    present = [classes[i] for i in np.unique(labels)]
    return any(GORE_CLASS.match(c) for c in present) and any(FRONT_BACK_CLASS.match(c) for c in present)


def one_family(prob, labels, classes, allowed, centroids, cut_graph, cut):
    """``(prob, labels, notes)`` with a front and back skirt's gores given to its front or
    back base (see the module), or everything as it was.

    ``centroids`` (m, 3) face centroids in the garment frame (z: the front axis),
    ``cut_graph`` the cut's face pairs (their ``area``), ``cut(prob, allowed)`` the graph cut.
    """
    from garment_studio.pattern.labels import display_name
    from garment_studio.segment.graphcut import without_classes

    index = {c: i for i, c in enumerate(classes)}
    gores = [i for i, c in enumerate(classes) if GORE_CLASS.match(c)]
    front_back = [i for i, c in enumerate(classes) if FRONT_BACK_CLASS.match(c)]
    front, back = index.get("skirt_front", -1), index.get("skirt_back", -1)
    area = np.asarray(cut_graph.area, dtype=np.float64)
    in_gores, in_front_back = np.isin(labels, gores), np.isin(labels, front_back)
    allowed = np.asarray(allowed, dtype=np.int64)
    if (
        not in_gores.any()
        or area[in_front_back].sum() <= area[in_gores].sum()
        or not np.isin([front, back], allowed).all()
    ):
        return prob, labels, []
    skirt = in_gores | in_front_back
    z = centroids[:, 2]
    on_front = z > 0.5 * (z[skirt].min() + z[skirt].max())
    prob = np.array(prob, dtype=np.float64, copy=True)
    mass = prob[:, gores].sum(axis=1)
    prob[:, front] += np.where(on_front, mass, 0.0)
    prob[:, back] += np.where(on_front, 0.0, mass)
    share = 100 * area[in_gores].sum() / area[skirt].sum()
    prob, allowed = without_classes(prob, gores, allowed)
    note = (
        f"the network gave {share:.0f} % of a skirt cut as a front and a back to gores: "
        f"they went to the {display_name(classes[front])} and the {display_name(classes[back])}"
    )
    return prob, cut(prob, allowed), [note]

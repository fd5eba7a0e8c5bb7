"""Gored skirts: the gores are counted and numbered from the mesh's seam lines (segment.gores)."""

from __future__ import annotations

import re
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest
from one_hot import one_hot

from garment_studio.mesh.corpus import default_corpus_root, iter_corpus
from garment_studio.pattern.labels import canonical_labels
from garment_studio.segment.features import face_pairs, normalised_vertices
from garment_studio.segment.gores import gore_data_term
from garment_studio.segment.graphcut import refine
from garment_studio.segment.train import class_labels

pytestmark = pytest.mark.skipif(not default_corpus_root().is_dir(), reason="corpus not present")
GORE = re.compile(r"skirt_panel_(\d+)$")
CLASSES = canonical_labels()


@pytest.fixture(scope="module")
def gored():
    """The smallest corpus garment with a many-panel skirt: (garment, true class per face, gore count)."""
    found = [cg for cg in iter_corpus() if "skirt_panel_2" in set(cg.load(labels=True).label_names)]
    if not found:
        pytest.skip("no many-panel skirt in the corpus")
    garment = min(found, key=lambda c: c.mesh_path.stat().st_size).load()
    truth = class_labels(garment, CLASSES)
    gores = sum(bool(GORE.match(CLASSES[k])) for k in np.unique(truth))
    return garment, truth, gores


def _renumbered(truth: np.ndarray, number) -> np.ndarray:
    """``truth`` with every gore k labelled as gore ``number(k)`` instead."""
    out = truth.copy()
    for k in np.unique(truth):
        if m := GORE.match(CLASSES[k]):
            out[truth == k] = CLASSES.index(f"skirt_panel_{number(int(m.group(1)))}")
    return out


def test_gores_are_counted_and_numbered_from_the_seam_lines(gored):
    """A labelling with half the gores (each pair merged, numbered from 1) becomes the
    true one: the count, the numbering and the boundaries come from the seam lines."""
    garment, truth, gores = gored
    graph = face_pairs(garment)
    wrong = _renumbered(truth, lambda k: 1 + k // 2)
    gore_faces = np.isin(truth, [CLASSES.index(f"skirt_panel_{k}") for k in range(gores)])
    assert np.mean(wrong[gore_faces] == truth[gore_faces]) < 0.5
    recount = gore_data_term(one_hot(wrong), wrong, CLASSES, garment, graph)
    assert recount.found == gores and recount.called_gored
    assert sorted(CLASSES[c] for c in recount.columns) == sorted(f"skirt_panel_{k}" for k in range(gores))
    prob = recount.prob
    # The data term alone (gore between the two nearest seams) ...
    assert np.mean(prob.argmax(axis=1)[gore_faces] == truth[gore_faces]) > 0.9
    # ... and after the cut, which moves the boundaries onto the seam lines.
    allowed = np.union1d(np.unique(truth), recount.columns)
    labels = refine(prob, graph, rings=16, allowed=allowed, zone_weight=0.06)
    assert np.mean(labels == truth) > 0.97
    # The rest of the garment is left as it was labelled.
    assert np.array_equal(prob.argmax(axis=1)[~gore_faces], wrong[~gore_faces])


def test_no_recount_without_seam_lines_or_a_skirt(gored):
    garment, truth, _ = gored
    graph = face_pairs(garment)
    # A remesh or a scan: no seam lines, nothing to count.
    assert gore_data_term(one_hot(truth), truth, CLASSES, garment, replace(graph, pair_continuation=None)) is None
    # A skirt the labels do not call gored (its gores all named the front): the seams
    # are found, but the labels are not called gored (segment.infer then asks for evidence).
    is_gore = np.array([bool(GORE.match(c)) for c in CLASSES])
    one_panel = np.where(is_gore[truth], CLASSES.index("skirt_front"), truth)
    assert not gore_data_term(one_hot(one_panel), one_panel, CLASSES, garment, graph).called_gored
    # No skirt: nothing to count.
    no_skirt = np.where(is_gore[truth], CLASSES.index("torso_front_left"), truth)
    no_skirt[np.isin(no_skirt, [CLASSES.index(c) for c in CLASSES if c.startswith("skirt_")])] = 0
    assert gore_data_term(one_hot(no_skirt), no_skirt, CLASSES, garment, graph) is None


def _cut(graph):
    from garment_studio.segment.infer import network_cut

    return lambda prob, allowed: network_cut(prob, graph, allowed)


def test_a_gored_skirt_called_one_panel_is_recounted_on_seam_evidence(gored):
    """Labels that do not call the skirt gored (a model that never saw one) are replaced
    only because the recount's boundaries run on the seam lines and theirs do not."""
    from garment_studio.segment.infer import recount_gores

    garment, truth, gores = gored
    graph = face_pairs(garment)
    is_gore = np.array([bool(GORE.match(c)) for c in CLASSES])
    one_panel = np.where(is_gore[truth], CLASSES.index("skirt_front"), truth)
    allowed = np.union1d(np.unique(truth), np.unique(one_panel))
    prob, labels, note = recount_gores(
        one_hot(one_panel), one_panel, CLASSES, garment, graph, allowed, None, _cut(graph)
    )
    assert np.mean(labels == truth) > 0.97
    assert note.startswith(
        f"the skirt's {gores} gores were counted and numbered on the mesh's seam lines (the network found 0;"
    )

    # With a template the gores found must be its own, its required ones all there.
    def template(required, optional=0):
        names = [(f"skirt_panel_{k}", k >= required) for k in range(required + optional)]
        return SimpleNamespace(panels=[SimpleNamespace(label=n, optional=o) for n, o in names])

    def recount(t):
        return recount_gores(one_hot(one_panel), one_panel, CLASSES, garment, graph, allowed, t, _cut(graph))

    assert recount(template(gores)) is not None
    assert recount(template(gores - 2, optional=4)) is not None
    assert recount(template(gores + 1)) is None  # a gore the seams do not show
    assert recount(template(gores - 1)) is None  # more gores than the template has


def test_godet_seams_are_not_taken_for_gores():
    """A skirt with godets (inserts sewn into slits) shows partial vertical seams that
    count as gore seams, but cutting the skirt into gores there follows the seam
    lines no better: its labels stay."""
    from garment_studio.segment.infer import recount_gores

    found = [cg for cg in iter_corpus() if any(n.startswith("ins_") for n in cg.load().label_names)]
    if not found:
        pytest.skip("no skirt with godets in the corpus")
    garment = min(found, key=lambda c: c.mesh_path.stat().st_size).load()
    truth = class_labels(garment, CLASSES)
    graph = face_pairs(garment)
    assert gore_data_term(one_hot(truth), truth, CLASSES, garment, graph) is not None  # seams are found
    assert recount_gores(one_hot(truth), truth, CLASSES, garment, graph, np.unique(truth), None, _cut(graph)) is None


def test_a_skirt_piece_no_seam_reaches_goes_by_its_angle(gored):
    """Faces labelled skirt but cut off from the skirt (a wrong label on the bodice) get the
    gore at their angle around the body."""
    garment, truth, gores = gored
    graph = face_pairs(garment)
    centroids = normalised_vertices(garment)[0][garment.faces].mean(axis=1)
    island = truth == CLASSES.index("torso_back_left")
    assert island.any()
    labels = np.where(island, CLASSES.index("skirt_panel_0"), truth)
    recount = gore_data_term(one_hot(labels), labels, CLASSES, garment, graph)
    assert recount.found == gores
    got = recount.prob.argmax(axis=1)
    # The true gore of the skirt faces at the same angle around the body (within 2 degrees;
    # the seams wander by more, so not every face agrees).
    skirt = np.isin(truth, recount.columns)
    d = centroids - centroids[recount.region].mean(axis=0)
    angle = np.degrees(np.arctan2(d[:, 0], d[:, 2]))
    same = [np.bincount(truth[skirt][np.abs((angle[skirt] - a + 180) % 360 - 180) < 2]).argmax() for a in angle[island]]
    assert np.mean(got[island] == np.array(same)) > 0.7  # 0.82; every face one gore without the rule


def _seam_angles(lines, **kw):
    """The gore seams found on vertical seam lines ``[(degrees, total length)]`` of a unit-height skirt."""
    from garment_studio.segment.gores import gore_seams

    centroids, pairs, length = [], [], []
    for angle, total in lines:
        for y in np.linspace(0.0, 1.0, 10):
            for side in (-0.2, 0.2):  # the two faces either side of the line
                t = np.radians(angle + side)
                centroids.append([np.sin(t), y, np.cos(t)])
            pairs.append([len(centroids) - 2, len(centroids) - 1])
            length.append(total / 10)
    centroids = np.array(centroids)
    return gore_seams(
        centroids, np.ones(len(centroids), bool), np.array(pairs), np.array(length), np.ones(len(pairs), bool), **kw
    )[1]


def test_a_stray_seam_line_beside_a_gore_seam_is_no_gore():
    # Six seams 60 degrees apart, and weaker stray lines 12 degrees beside two of
    # them (dress_2002_004 shows one at its right side): six gores, not eight.
    angles = _seam_angles([(a, 0.5) for a in range(0, 360, 60)] + [(72, 0.3), (252, 0.3)])
    assert len(angles) == 6
    off = (np.sort(np.mod(angles + 1.0, 360)) - 1.0) - np.arange(0, 360, 60)
    assert np.all(np.abs(off) <= 1.0), angles


def test_a_gore_seam_the_labels_half_miss_counts_where_they_call_the_skirt_gored():
    # One of six seams shows 15 % of the others' length (the labels put most of it
    # outside the skirt: dress_2001_003's seam at -103 degrees with a fold model,
    # 0.20-0.27 of the strongest), two stray lines 30 degrees from any seam 6 %.
    from garment_studio.segment.gores import SEAM_PEAK_SHARE_GORED

    lines = [(a, 2.0 if a else 0.3) for a in range(0, 360, 60)] + [(150, 0.12), (330, 0.12)]
    angles = _seam_angles(lines, peak_share=SEAM_PEAK_SHARE_GORED)
    off = (np.sort(np.mod(angles + 1.0, 360)) - 1.0) - np.arange(0, 360, 60)
    assert len(angles) == 6 and np.all(np.abs(off) <= 1.0), angles
    # Where they do not (a godet skirt's partial seams would pass), the weak seam does not count.
    assert len(_seam_angles(lines)) == 5


def test_gores_whose_boundaries_miss_the_seam_lines_are_refused(gored, monkeypatch):
    """Even where the labels call the skirt gored, the recount must run its boundaries on
    seam lines (GORE_MIN_PRECISION): the true gores do (0.37-0.70 of their length on the
    corpus), eleven "gores" a fold model's labels had counted on a coarse circle skirt's
    stray chains did not (0.08)."""
    from garment_studio.segment import infer

    garment, truth, gores = gored
    graph = face_pairs(garment)
    wrong = _renumbered(truth, lambda k: 1 + k // 2)
    everything = np.arange(len(CLASSES))
    taken = infer.recount_gores(one_hot(wrong), wrong, CLASSES, garment, graph, everything, None, _cut(graph))
    assert taken is not None
    monkeypatch.setattr(infer, "GORE_MIN_PRECISION", 0.99)
    assert infer.recount_gores(one_hot(wrong), wrong, CLASSES, garment, graph, everything, None, _cut(graph)) is None

"""Trouser legs' cuffs and flares found on the mesh's ring seams (segment.bands)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from one_hot import one_hot

from garment_studio.mesh.corpus import default_corpus_root, iter_corpus
from garment_studio.pattern.labels import canonical_labels
from garment_studio.segment.bands import SIDES, band_data_term, leg_classes
from garment_studio.segment.features import face_pairs
from garment_studio.segment.infer import network_cut
from garment_studio.segment.train import class_labels

pytestmark = pytest.mark.skipif(not default_corpus_root().is_dir(), reason="corpus not present")
CLASSES = canonical_labels()
INDEX = {c: i for i, c in enumerate(CLASSES)}


def _bands_of(truth: np.ndarray) -> set[str]:
    present = set(np.unique(truth).tolist())
    return {
        name
        for side in SIDES
        for name, (front, back) in leg_classes(side).items()
        if name != "leg" and {INDEX[front], INDEX[back]} & present
    }


def _legs_only(truth: np.ndarray) -> np.ndarray:
    """``truth`` with every cuff and flare labelled as the leg above it (front to front)."""
    out = truth.copy()
    for side in SIDES:
        names = leg_classes(side)
        for band in ("cuff", "flare"):
            for k in (0, 1):
                out[truth == INDEX[names[band][k]]] = INDEX[names["leg"][k]]
    return out


@pytest.fixture(scope="module")
def one_band_trousers():
    """Corpus trousers whose legs end in cuffs only or flares only: (garment, truth, band)."""
    found = []
    for item in iter_corpus():
        if item.category != "pants":
            continue
        garment = item.load()
        truth = class_labels(garment, CLASSES)
        bands = _bands_of(truth)
        if len(bands) == 1:
            found.append((garment, truth, bands.pop()))
    if not found:
        pytest.skip("no trousers with one kind of leg end in the corpus")
    return found


def test_leg_ends_are_found_on_the_ring_seams(one_band_trousers):
    """Legs labelled down to the hem (a network that never saw the design's cuffs) get
    their cuffs or flares back: the kind from the legs' flare, the boundaries from the
    ring seams."""
    recounted = 0
    for garment, truth, band in one_band_trousers:
        graph = face_pairs(garment)
        legs_only = _legs_only(truth)
        recount = band_data_term(one_hot(legs_only), legs_only, CLASSES, garment, graph)
        if recount is None:
            continue  # its ring seams do not show as seam lines (gathered)
        recounted += 1
        assert recount.bands == (band,) and not recount.called
        labels = network_cut(recount.prob, graph, np.unique(truth))
        ends = truth != legs_only
        assert np.mean(labels[ends] == truth[ends]) > 0.95  # 0.98-0.99; 0 without the recount
        assert np.mean(labels == truth) > 0.99
    assert recounted >= 2  # pants_1002_001 (flares) and pants_2004_001 (cuffs)


def test_legs_must_agree_and_show_their_rings(one_band_trousers):
    # A garment whose leg ends are found, then the same with what the step needs taken away.
    for garment, truth, _ in one_band_trousers:
        graph = face_pairs(garment)
        legs_only = _legs_only(truth)
        prob = one_hot(legs_only)
        if band_data_term(prob, legs_only, CLASSES, garment, graph) is not None:
            break
    else:
        pytest.fail("no leg ends found on the corpus trousers")
    assert band_data_term(prob, legs_only, CLASSES, garment, replace(graph, pair_continuation=None)) is None
    # No seam line on the right leg: one leg shows a ring and the other none (these
    # trousers' leg seams are not gathered enough to show as roughness steps).
    right = np.isin(truth, [INDEX[c] for names in leg_classes("right").values() for c in names])
    on_right = right[graph.pairs[:, 0]] | right[graph.pairs[:, 1]]
    no_lines = replace(graph, pair_continuation=np.where(on_right, np.pi, graph.pair_continuation))
    assert band_data_term(prob, legs_only, CLASSES, garment, no_lines) is None
    # One leg only (the other labelled something else): no second leg to agree.
    one_leg = np.where(right, INDEX["waistband_front"], legs_only)
    assert band_data_term(one_hot(one_leg), one_leg, CLASSES, garment, graph) is None
    # A template without the legs' ends: nothing to recount them into.
    assert band_data_term(prob, legs_only, CLASSES, garment, graph, np.unique(legs_only)) is None


@pytest.mark.parametrize("seam_lines", [True, False])
def test_true_labels_are_kept(seam_lines):
    """A labelling that is right is not overruled, also where a ring seam does not show
    (pants_2001_001's gathered cuff tops, pants_4001_001's cuff-to-flare seams), and on a
    mesh without seam lines (a scan's, a remeshed export's), whose rings show only as
    gathers: there a band no ring shows is no phantom."""
    from garment_studio.segment.infer import recount_bands

    def cut(prob, allowed):
        return network_cut(prob, graph, allowed)

    kept = 0
    for item in iter_corpus(category="pants"):
        garment = item.load()
        truth = class_labels(garment, CLASSES)
        graph = face_pairs(garment)
        if not seam_lines:
            graph = replace(graph, pair_continuation=np.full(len(graph.pairs), np.pi))
        recount = recount_bands(one_hot(truth), truth, CLASSES, garment, graph, np.arange(len(CLASSES)), cut)
        if recount is not None:
            kept += 1
            assert np.mean(recount[1] == truth) > 0.99, item.name  # 0.998-0.999
    # The trousers whose ring seams all show as seam lines are refined, not relabelled;
    # without seam lines the labels are kept as they are.
    assert kept if seam_lines else not kept


def _relabelled_ends(garment, truth, band, lower, upper, above=True):
    """``truth`` with each leg's end relabelled: the lower half of its true ``band`` as the
    ``lower`` band, the upper half (and, ``above``, as tall a strip of the leg above it) as
    the ``upper`` band (``"cuff"`` or ``"flare"``, front to front)."""
    from garment_studio.segment.bands import boundary_edges, hem_faces
    from garment_studio.segment.features import normalised_vertices
    from garment_studio.segment.gores import region_distances

    V = normalised_vertices(garment)[0]
    centroids = V[garment.faces].mean(axis=1)
    graph = face_pairs(garment)
    boundary = boundary_edges(V, garment.faces)
    leg_of = {s: np.isin(truth, [INDEX[c] for v in leg_classes(s).values() for c in v]) for s in SIDES}
    out = truth.copy()
    for side, other in zip(SIDES, SIDES[::-1], strict=True):
        names = {k: [INDEX[c] for c in v] for k, v in leg_classes(side).items()}
        hem = hem_faces(boundary, leg_of[side], leg_of[other])
        rows, dist = region_distances(centroids, leg_of[side], graph.pairs, [hem])
        top = float(np.max(dist[0][np.isin(truth[rows], names[band])]))
        for k in (0, 1):  # front, back
            here = np.isin(truth[rows], [names[n][k] for n in (names if above else [band])])
            out[rows[here & (dist[0] < 0.5 * top)]] = names[lower][k]
            out[rows[here & (dist[0] >= 0.5 * top) & (dist[0] < 1.5 * top)]] = names[upper][k]
    return out


def test_a_band_across_a_ring_seam_is_taken_off(one_band_trousers, monkeypatch):
    """Labels with a cuff the legs do not have, across the ring seam at the top of their
    flares or cuffs (as the network put on pants_1002_001's flares), contradict the seam:
    the legs are recounted from the rings, also where the recount's fit to the seam lines
    alone would not be evidence enough."""
    from garment_studio.segment import infer
    from garment_studio.segment.infer import recount_bands

    monkeypatch.setattr(infer, "seam_evidence", lambda fit, head_fit: False)
    checked = 0
    for garment, truth, band in one_band_trousers:
        graph = face_pairs(garment)

        def cut(prob, allowed, graph=graph):
            return network_cut(prob, graph, allowed)

        def recount(labels, garment=garment, graph=graph, cut=cut):
            return recount_bands(one_hot(labels), labels, CLASSES, garment, graph, np.arange(len(CLASSES)), cut)

        found = band_data_term(one_hot(truth), truth, CLASSES, garment, graph)
        if found is None:
            continue  # its ring seams do not show as seam lines (gathered)
        assert not found.crossed  # the true labels' boundaries run on their rings
        phantom = _relabelled_ends(garment, truth, band, "flare", "cuff")
        assert np.mean(phantom != truth) > 0.03
        found = band_data_term(one_hot(phantom), phantom, CLASSES, garment, graph)
        assert found.bands == (band,) and found.crossed and found.fewer and not found.called
        taken = recount(phantom)
        assert taken is not None and np.mean(taken[1] == truth) > 0.99
        # One band across the ring, of the other kind: no band too many, so the
        # crossing alone does not overrule the labels.
        swapped = "cuff" if band == "flare" else "flare"
        assert recount(_relabelled_ends(garment, truth, band, swapped, swapped)) is None
        checked += 1
    assert checked >= 2


def test_a_band_inside_a_band_on_no_seam_is_taken_off(one_band_trousers, monkeypatch):
    """Labels that split a leg's end in two where the mesh shows neither a seam line nor
    gathers (as the network split pants_1002_001's flares into a cuff above a flare)
    have a band too many: the legs are recounted from the rings.  The true labels of
    cuffs and flares that meet on a gathered seam stay (test_true_labels_are_kept)."""
    from garment_studio.segment import infer
    from garment_studio.segment.infer import recount_bands

    monkeypatch.setattr(infer, "seam_evidence", lambda fit, head_fit: False)
    checked = 0
    for garment, truth, band in one_band_trousers:
        graph = face_pairs(garment)
        if band_data_term(one_hot(truth), truth, CLASSES, garment, graph) is None:
            continue  # its ring seams do not show as seam lines (gathered)
        split = _relabelled_ends(garment, truth, band, "flare", "cuff", above=False)
        assert np.mean(split != truth) > 0.02
        found = band_data_term(one_hot(split), split, CLASSES, garment, graph)
        assert found.bands == (band,) and found.fewer and not found.crossed and not found.gathered

        def cut(prob, allowed, graph=graph):
            return network_cut(prob, graph, allowed)

        taken = recount_bands(one_hot(split), split, CLASSES, garment, graph, np.arange(len(CLASSES)), cut)
        assert taken is not None and np.mean(taken[1] == truth) > 0.99
        checked += 1
    assert checked >= 2


def test_a_gathered_ring_is_one_ring():
    """A leg whose cloth wrinkles in a narrow band at 0.2 (a seam gathered on both
    sides): its two edges are steps both ways, but one ring (2 WINDOW bins apart at
    most); a gathered flare below 0.1 is a ring of its own."""
    from garment_studio.segment.bands import gathered_rings

    dist = np.linspace(0.0, 0.5, 5001)
    every, area = np.ones(len(dist), dtype=bool), np.ones(len(dist))
    band = (dist > 0.2) & (dist < 0.215)
    rings = gathered_rings(dist, every, np.where(band, 5.0, 1.0), area, 0.45)
    assert len(rings) == 1 and 0.195 < rings[0] < 0.22
    rings = gathered_rings(dist, every, np.where(band | (dist < 0.1), 5.0, 1.0), area, 0.45)
    assert len(rings) == 2 and abs(rings[0] - 0.1) < 0.005


@pytest.fixture(scope="module")
def cuffed_flares():
    """Corpus trousers whose legs end in a flare below a cuff: (garment, face pairs, truth)."""
    found = []
    for item in iter_corpus(category="pants"):
        garment = item.load()
        truth = class_labels(garment, CLASSES)
        if _bands_of(truth) == {"cuff", "flare"}:
            found.append((garment, face_pairs(garment), truth))
    if not found:
        pytest.skip("no trousers with cuffs and flares in the corpus")
    return found


def test_gathered_rings_are_the_true_seams(cuffed_flares):
    """Where the roughness steps up a leg is where the true cuff and flare seams are:
    every ring found lies within 0.025 of one (0.001-0.021: the short flares of
    pants_2001_001 fall early), and two
    of the three such corpus trousers show both of each leg's seams."""
    from garment_studio.segment.bands import boundary_edges, gathered_rings, hem_distance, part_seams
    from garment_studio.segment.features import face_roughness, normalised_vertices

    both = 0
    for garment, graph, truth in cuffed_flares:
        V = normalised_vertices(garment)[0]
        centroids = V[garment.faces].mean(axis=1)
        boundary = boundary_edges(V, garment.faces)
        roughness = face_roughness(graph)
        found_both = True
        for side, other in zip(SIDES, SIDES[::-1], strict=True):
            leg = [[INDEX[c] for c in names] for names in leg_classes(side).values()]
            region = np.isin(truth, sum(leg, []))
            away = np.isin(truth, [INDEX[c] for names in leg_classes(other).values() for c in names])
            dist = hem_distance(boundary, centroids, graph.pairs, region, away)
            seams = part_seams(truth, leg, region, dist, graph)
            rings = gathered_rings(dist, region, roughness, graph.area, 0.9 * float(np.max(dist[region])))
            assert all(min(abs(r - s) for s in seams) < 0.025 for r in rings), (rings, seams)
            found_both &= len(rings) == 2
        both += found_both
    assert both >= min(2, len(cuffed_flares))


def test_a_flare_run_up_over_its_cuff_is_recounted_on_the_gathers(cuffed_flares):
    """The flares labelled up over the cuffs (a fold network's pants_2001_001 and
    pants_1005_001), on the mesh as simulated and with its seam lines taken away: the
    cuffs' gathered seams show where the labels have no boundary, so the legs are
    recounted (fold networks: 80-85 -> 97-99 %)."""
    from garment_studio.segment.infer import recount_bands

    recounted = 0
    for garment, graph, truth in cuffed_flares:
        flares = truth.copy()
        for side in SIDES:
            names = leg_classes(side)
            for k in (0, 1):
                flares[truth == INDEX[names["cuff"][k]]] = INDEX[names["flare"][k]]
        for lines in (graph, replace(graph, pair_continuation=np.full(len(graph.pairs), np.pi))):

            def cut(prob, allowed, lines=lines):
                return network_cut(prob, lines, allowed)

            recount = recount_bands(one_hot(flares), flares, CLASSES, garment, lines, np.arange(len(CLASSES)), cut)
            if recount is None:
                continue  # a cuff seam that shows neither as a seam line nor as gathers
            recounted += 1
            assert np.mean(recount[1] == truth) > 0.97
    assert recounted >= 2


def test_a_band_no_ring_shows_stays_where_no_seam_line_could_show_it(cuffed_flares, monkeypatch):
    """On a mesh without seam lines only the gathers show rings; where they show one of
    a leg's two seams (pants_4001_001 remeshed: its cuff top steps 2.02 times), the band
    beyond it is no phantom, and the labels that have it are kept (taken, 86 % right)."""
    from garment_studio.segment import bands
    from garment_studio.segment.infer import recount_bands

    found = bands.gathered_rings
    monkeypatch.setattr(bands, "gathered_rings", lambda *args: sorted(found(*args))[:1])
    # ... and the other seam's gathers too weak over the labels' reach (as remeshed: 1.5).
    monkeypatch.setattr(bands, "labelled_gathers", lambda *args: False)
    tried = 0
    for garment, graph, truth in cuffed_flares:
        lines = replace(graph, pair_continuation=np.full(len(graph.pairs), np.pi))

        def cut(prob, allowed, lines=lines):
            return network_cut(prob, lines, allowed)

        recount = band_data_term(one_hot(truth), truth, CLASSES, garment, lines)
        if recount is None:
            continue
        tried += 1
        assert recount.fewer and not recount.lined
        assert recount_bands(one_hot(truth), truth, CLASSES, garment, lines, np.arange(len(CLASSES)), cut) is None
    assert tried

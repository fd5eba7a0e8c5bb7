"""Two-stage constrained flattening of every panel of a garment (the paper's eq. 7-16).

``prepare(garment, match) -> System`` once per segmentation, then
``solve(system, weights, toggles, start=None)``: a generator that yields every
iteration's UVs and energies and can be dropped between yields.

The energy, per panel, with every term dimensionless (lengths over a panel
length scale, areas over the panel area), so the same weights mean the same in
mm or m and at 5k or 30k faces::

    E = w_boundary (E_straight + E_curve) + w_sym (E_inner + E_seam)
        + w_stretch E_stretch + w_rigid E_rigid

- ``E_rigid``: ARAP, sum_f a_f ||J_f - R_f||^2 with a_f = area_f / panel area,
  J_f the Jacobian from the 3D triangle to the pattern, R_f its closest rotation.
- ``E_stretch``: anisotropic (Pietroni et al. 2022): the 3D lengths of the
  pattern's unit weft (u) and warp (v) steps should be 1.  The local step
  normalises the columns of J^-1 (the 3D pre-images of the pattern axes) and
  the global step pulls J towards that target.  Shear is left to E_rigid.
  Scaled by STRETCH_SCALE (measured against the corpus's true patterns).
- ``E_straight``: vertices of a straight segment on the chord between its two
  corners, a 1D Bezier whose end points are the corner unknowns, so the line
  may move and turn while staying linear.  Only the distance across the line
  (along its stage-1 normal) is penalised, so vertices may slide along it:
  pinning their stage-1 spacing too pulled pieces off their true patterns
  (corpus panels within 1.1x libigl ARAP's truth rms: 93.6 % -> 95.0 %).  This
  couples u and v, so with lines held u and v are solved as one system.
- ``E_curve``: vertices on a clamped cubic B-spline whose interior control
  points are extra unknowns and whose end control points *are* the corner
  vertices (eq. 8 enforced by substitution instead of multipliers), knots at
  stage-1 curvature peaks, parameters from stage 1 with parameter correction
  (so residuals are normal to the curve), plus ``alpha |r'|^2 + beta |r''|^2``
  (eq. 11-12, scaled by SMOOTH_SCALE).
- ``E_inner``: key nodes (segment ends, control points) of mirrored segments of
  one panel reflect through an axis (eq. 13) whose direction is fitted after
  stage 1 and whose offset is free: linear rows, in the factorised matrix.
- ``E_seam``: the two sides of every sewn seam get the same length (times the
  template's ease), linearised along the stage-1 tangents of their lines and
  splines; these rows couple u and v and several panels, so they enter the
  solve as a low-rank (Woodbury) update of the factorised matrix.  Their targets
  are refreshed every iteration (Newton-like: the rows' value at the current
  layout minus the sides' true polyline length difference), so the fixed
  point has the true lengths equal; with target 0 the linearisation error left
  up to 1.5 mm on plain seams.  Cross-panel mirror pairs (left and right
  pieces congruent, eq. 14's reflection) are a separate toggle, ``mirror``:
  linear rows through the reflection between the two pieces fitted after
  stage 1, like inner symmetry's (see :func:`_symmetry_rows`).

Constraints that the draped panel contradicts (a "straight" segment bending
by more than STRAIGHT_LIMIT, a curve its spline cannot follow, a seam whose
sides differ by more than MAX_EASE and SEAM_FREE_MM, mirror pairs off by more than SYM_LIMIT)
are left free and reported in ``system.cache`` / the pattern's problems: they
come from the drape (measured: corners of freed lines are as exact as those of
held ones), from template corners or gathers, and forcing them pulls pieces
off their true patterns.

All constraint unknowns are linear in the global step, and every term's matrix
is fixed for a weight setting, so one sparse factorisation (per weight and
toggle setting) serves every iteration; only right-hand sides change.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np
import scipy.sparse as sp

from garment_studio.flatten import bspline
from garment_studio.flatten.prior import FLAT_ACROSS_UP, horizontal_stretch
from garment_studio.pattern.labels import mirror_label

# A boundary deviation of REF_FRACTION * sqrt(panel area) costs as much as a
# unit strain over the whole panel: stiff, because pattern makers measure
# straightness in tenths of a millimetre on pieces half a metre across.
REF_FRACTION = 0.01
STAGE1_ITERATIONS = 5
STAGE2_ITERATIONS = 15
WARM_ITERATIONS = 10
DEGENERATE_AREA = 1e-10
# An opened dart (flatten.darts) whose panel, flattened alone without constraints,
# opens it by less than this is closed again: its legs would cross or nearly touch.
# Corpus, true labels: of the 61 dart lines found, 28 open by less (-8.7 to 3.8
# degrees), 4 more are closed with their mirror image (DART_MIRROR_TOLERANCE) and 29
# stay open; the true patterns' darts open 7-15 degrees.  At 2 degrees, the backs of
# pants_1004_001 and pants_1005_001 kept darts opening 3.1-3.7 degrees and their
# outlines crossed themselves.  The 21 pieces with open darts: truth rms 8.28 -> 5.99
# mm (20 nearer), D 0.0151 -> 0.0109; none crosses itself or flips a triangle.  The
# stretch prior opens the darts wider (the drape's stretch at the waist hid them:
# pants_2002_001's backs 0.1-2.4 -> 1.3-3.8 degrees, the true ones 9-10), and at 3
# degrees 35 darts stay open instead of 29, 34 on a true dart line, no outline crosses
# itself, mean truth rms 7.05 -> 7.01 mm; the remeshed copies open the same 4 (at
# 2.5 degrees 39 open, one closing to a 0.3 degree sliver in the constrained solve).
DART_MIN_OPENING = np.deg2rad(3.0)
# A dart of a left or right panel stays open only where the mirror panel opens one
# within this share of the garment's diagonal of its point's mirror image.
DART_MIRROR_TOLERANCE = 0.03
# The derivative penalties alpha |r'|^2 + beta |r''|^2 (eq. 12) pull a curve shorter
# and straighter; with the arc-length normalisation they are O(1) even for a good
# curve, so they are scaled down until they only regularise the control polygon
# and do not shrink the piece against the stretch terms.
SMOOTH_SCALE = 1e-5
# Seam length term: a length error dL on a seam costs about SEAM_LENGTH_SCALE * dL^2
# / panel area, against about dL^2 / area for the stretch terms to change it.
SEAM_LENGTH_SCALE = 100.0
# Symmetry is linear (see _symmetry_rows): the key nodes of mirrored segments map
# through a reflection fitted after stage 1 (a panel's own axis, whose offset is
# free, or the reflection between two pieces, wherever they lie), as stiff as the
# straight lines.  Targets refitted every local step (the symmetric average of where
# the key nodes are) froze the key nodes wherever the first stage-2 step put them:
# with the long sides of a flared gore held straight that left dress_2002_004's
# skirt_panel_5 4 % too wide at the waist (D 0.0104 without symmetry, 0.0316 with
# it, still 0.0297 after 60 iterations), and a flared cuff its stage-1 width.
SYM_LINEAR_STIFFNESS = 1.0
# Seam lengths join a cold solve only after the first third of stage 2, and which
# seams are held is decided on the layout then: a straightened line can give a side
# its true length, and holding a seam that the template calls plain but the true
# pattern eases pulled both sides to their average.
SEAM_LATE = True
# A panel takes the rotation-field restart of stage 1 when it has fewer inverted
# faces, or as many and at most this share of the LSCM result's ARAP energy (see
# _restart_stage1).
RESTART_ENERGY_SHARE = 0.5
# A "straight" segment bending more than this share of its length after stage 1 is
# left free.  The bend comes from the drape, not from misplaced corners: 70 % of
# the freed segments have both corners within 2 mm of a true pattern corner (68 %
# of the held ones), and 80 % of the straight segments bent by more than 1 % are
# straight (within 0.5 %) in their true patterns.  Holding them once cost accuracy
# because refitted symmetry targets froze the corners (see SYM_LINEAR_STIFFNESS) and
# seams were held whose true pattern eases them (see SEAM_LATE); with both fixed,
# corpus panels within 1.1x libigl ARAP's truth rms / straight and curved segments
# held (20 garments, 235 panels): 1 %: 99.6 % / 49.8 %; 1.5 %: 95.3 % / 59.9 %;
# 2 %: 94.5 % / 66.9 %; 2.5 %: 94.5 % / 70.2 %; 3 %: 94.9 % / 72.7 %.  With the line
# refits (LINE_REFITS) every held line ends within 0.02 mm of its chord, and then
# 5 %: 94.9 % / 81.7 %, but the D of dress_1001_001 rises to 2.4x libigl ARAP's
# (1.8x at 2.5 %); 8 %: 91.1 % / 85.2 %, D up to 8.6x ARAP's (tshirt_4001_003's
# collar, which the automatic template calls straight).  With the stretch guard
# (BENT_STRETCH_LIMIT) on lines bent past BENT_GUARD_FROM: 3.5 %: 94.9 % / 74.7 %,
# mean truth rms 8.69 mm, D at most 1.89x ARAP's; 5 %: 94.0 % / 78.0 %, 8.63 mm,
# 1.77x; 8 %: 93.2 % / 78.6 %, 8.58 mm, 1.94x (2.5 % unguarded: 8.75 mm, 1.76x).
# Toggles.bent holds them all (guarded too), up to BENT_MAX.
STRAIGHT_LIMIT = 0.05
# Stage-2 iterations (shares of them) after which the held lines' directions are
# refitted where the solve has turned them (see _refit_lines).
# Two refits took the worst held line of the corpus (a collar that the automatic
# template calls straight, bent 21 % by the drape, held with Toggles.bent) from
# 12 mm (none) and 1.7 mm (one) to 0.19 mm off its chord.  A refit is skipped when
# every held line is already within LINE_REFIT_TOL of its chord.
LINE_REFITS = (0.5, 0.8)
LINE_REFIT_TOL = 0.02  # mm
# A panel whose stretch D its held straight lines bent by more than BENT_GUARD_FROM
# raise past this multiple of its stage-1 D (stretch and rigidity only) gets those
# lines released again, and a cold solve goes on for WARM_ITERATIONS without them.
# The bound is the issue's (D at most twice libigl ARAP's) with a margin: stage 1 is
# less converged than ARAP, and at 2.0 dress_1001_001's D reached 2.17x ARAP's.
BENT_STRETCH_LIMIT = 1.5
BENT_GUARD_FROM = 0.025
# Lines bent past this share of their length are never straightened, Toggles.bent or
# not.  Corpus, automatic templates: of the free "straight" segments, the 106 that are
# straight in the true patterns bend at most 17.7 % in our flattening, 13 of the 51
# curved ones more than 25 %; a circle tier's sides bent 46-57 % (skirt_1004_001), and
# holding them sent a warm re-solve to D 2.6.
BENT_MAX = 0.25
# ... and a panel whose D rose past this multiple starts again from its stage-1 layout
# (with the panels whose lines it released): ten more iterations do not undo a line
# straightened against a 50 % bend (skirt_1004_001's tier stayed at D 0.13 from its
# stage-1 0.006).  Corpus, automatic templates, straighten bent lines, with BENT_MAX:
# mean truth rms 10.75 -> 8.13 mm, panels within 1.1x ARAP's 89.8 -> 94.5 %, flipped
# triangles 6 -> 0; the default moves 0.02 mm (restarting every released panel: 0.04);
# the garments' own specifications as templates: 6.74 -> 6.94 mm, 928 -> 933 lines held.
# At 6.0: automatic 8.20 mm and 92.8 %, specifications 6.83 mm and 930 held.
BENT_RESTART_LIMIT = 3.0
# Seams eased by more than this (gathers) are not length-constrained: the welded 3D
# mesh hides the gathers, so forcing the ratio would tear the piece.  Their achieved
# ratio is reported beside the template's.
MAX_EASE = 0.015
# ... and by more than this many mm: short seams (collars, waistbands, cuffs) whose
# stage-1 sides differ by 1.5 % differ by a millimetre or two, which is no gather.
# Corpus, automatic templates, seams held 287/538 (no floor), 344 (3 mm), 396 (6 mm),
# 431 (10 mm); truth rms and D unchanged up to 3 mm, at 6 mm the panels with darts
# moved 0.06 mm off their true patterns, at 10 mm 6 panels fell outside 1.1x ARAP's
# deviation and skirt_1003_001's D reached 2.01x ARAP's.
SEAM_FREE_MM = 3.0
# Mirror pairs whose key nodes do not mirror within this share of the panel size
# after stage 1 are not enforced (see _consistent_pairs).  Corpus, built-in templates,
# with Toggles.mirror: pairs held within a piece / between pieces, panels within
# 1.1x libigl ARAP's truth deviation, mean truth rms: 0.005: 39/162, 212/416,
# 216/235, 7.16 mm; 0.01: 75, 312, 214, 7.15 mm; 0.02: 95, 358, 211 (under the
# issue's 90 %), 7.18 mm.
SYM_LIMIT = 0.01
# A curve whose stage-1 outline is farther than this share of its length from its
# best spline is not smoothed (see _fit_segments).  Most of those are single cubics in
# the template (4 control points) that the drape bends by a few mm (median 2.5).
# Holding them pulls pieces off their true patterns: corpus, automatic templates,
# panels within 1.1x libigl ARAP's truth deviation / segments held / mean truth rms:
# 0.5 %: 94.0 % / 78.0 % / 8.41 mm; 1 %: 92.8 % / 83.5 % / 8.59 mm; 2 %: 92.3 % /
# 85.9 % / 8.64 mm.
CURVE_LIMIT = 0.005
# Whether a segment is too bent for a line (STRAIGHT_LIMIT, BENT_MAX) or too far
# from its spline (CURVE_LIMIT) is judged with its vertex-scale jitter left out: on
# the layout smoothed by JITTER_PASSES (1/4, 1/2, 1/4) passes, ends fixed, but never
# more than half an edge below the raw figure, and raw on segments of fewer than
# JITTER_MIN_VERTICES vertices (there smoothing takes shape off: a 3-vertex side bent
# 13 % came out 0.8 %).  Where a seam crosses the triangles (a scan, a remeshed export,
# predicted labels) the outline zigzags by about an edge, which is no bend or corner.
# What a line or curve held that way costs is checked by the stretch guard on its raw
# bend (see _release_costly_bent): unguarded, a remeshed trouser cuff reached 156x its
# unconstrained D and a waistband's curves 7.6x.  Test split with true labels, segments
# held, original / isotropically remeshed meshes: 259 / 172 -> 267 / 180 of 330 / 327;
# whole corpus (bench flatten): held 78.0 -> 80.3 % (curves 332 -> 365 of 473), panels
# within 1.1x libigl ARAP's truth rms 94.0 -> 94.5 %, mean truth rms 8.43 -> 8.39 mm,
# worst garment D over ARAP's 1.77x unchanged.
JITTER_PASSES = 4
JITTER_MIN_VERTICES = 12
# E_stretch is scaled so the paper's default weight (5 against rigid 1) acts as 0.5:
# measured on 8 corpus garments (66 panels) against their true patterns, the
# unconstrained result lands closer to the truth than libigl ARAP for 100 % of
# panels at 0.5:1, but for only 65 % at 5:1 (the anisotropic term lets shear
# grow where the draped cloth stretched around the body).
STRETCH_SCALE = 0.1
# Between pinned corners a straight side bent by more than this share of its length
# where the drag starts is not straightened (see _hold_pinned_lines).
PIN_LINE_LIMIT = STRAIGHT_LIMIT
# A user's pinned vertex (a corner dragged in the 2D editor) is held to its target by a
# proximal term this many times a vertex's share of the panel's stretch and rigidity
# stiffness: stiff enough that it lands within hundredths of a millimetre, soft enough
# for one sparse factorisation to stay well conditioned.
PIN_STIFFNESS = 1e4
# All panels are one sparse system, factorised whole: dress_1001_001 subdivided to 75k
# / 300k faces flattened in 9 / 40 s (1.7 GB at 300k), but at 1.2M faces the
# factorisation ran past 6 minutes.  Beyond this many faces prepare refuses.
MAX_FACES = 500_000
# A centre line at least this share of the outline sets the grain alone (_template_turn).
# Measured on the corpus (pieces more than 5 degrees off their true grain, of 235):
# 26 without, 25 at 0.05 (short centre fronts below a V neck and the trousers'
# crotch seams then vote alone: up to 15 degrees off), 20 at 0.1 and 0.15, 22 at
# 0.2, 24 at 0.25.
CENTRE_LINE_SHARE = 0.15
# Skirt pieces hang from the waist, so their grain runs plumb: where the template's
# directions turn one more than PLUMB_LIMIT away from the panel's 3D grain (by default
# the garment's up axis), that grain sets it (_orient).  A template of another design
# matches a skirt's outline badly more often than a bodice's: a dress template's skirt
# back has eight segments where the garment's has four.  Corpus, pieces more than 5
# degrees off their true grain: 20/235 with the template alone, 15 with the 3D grain
# for every skirt piece (the template's turn is the more precise where the two agree:
# median 0.28 -> 0.62 degrees), 14 with the limit at 10 or 15 degrees (only the six
# skirt pieces 18-66 degrees off change, to 0.1-4.0), 15 at 5.  (A template cutting a
# skirt on the bias would be overruled too: no built-in does.)
PLUMB_PIECES = ("skirt_front", "skirt_back", "skirt_panel")
PLUMB_LIMIT = np.radians(10.0)


class FlattenError(ValueError):
    """The garment cannot be flattened as given (too many faces)."""


def check_size(garment) -> None:
    """Raise :class:`FlattenError` for a garment past MAX_FACES (before any slow work)."""
    if garment.n_faces > MAX_FACES:
        raise FlattenError(
            f"the garment has {garment.n_faces:,} faces; flattening stops at {MAX_FACES:,} (300,000 took 40 s "
            "and 1.7 GB): decimate the mesh first, a pattern needs far fewer"
        )


def _ws(weights) -> float:
    """The stretch weight as the solver uses it (see STRETCH_SCALE)."""
    return weights.stretch * STRETCH_SCALE


@dataclass(frozen=True)
class Weights:
    """Energy weights (the paper's defaults) and the curve smoothness weights alpha, beta."""

    boundary: float = 5.0
    sym: float = 5.0
    stretch: float = 5.0
    rigid: float = 1.0
    alpha: float = 3.0
    beta: float = 3.0

    def __post_init__(self):
        for name, value in self.as_dict().items():
            if not np.isfinite(value) or value < 0:
                raise ValueError(f"The weight `{name}` must be a finite number >= 0, got {value!r}")
        if self.stretch + self.rigid <= 0:
            raise ValueError("The weights `stretch` and `rigid` must not both be 0")

    def as_dict(self) -> dict:
        return {k: float(getattr(self, k)) for k in ("boundary", "sym", "stretch", "rigid", "alpha", "beta")}

    @classmethod
    def parse(cls, text: str) -> Weights:
        """From ``"boundary=5,sym=5,stretch=5,rigid=1"`` (any subset) or four numbers ``"5,5,5,1"``."""
        parts = [p.strip() for p in text.split(",") if p.strip()]
        if parts and all("=" not in p for p in parts):
            names = ("boundary", "sym", "stretch", "rigid", "alpha", "beta")
            if len(parts) > len(names):
                raise ValueError(f"at most {len(names)} weights, got {len(parts)}")
            return cls(**{n: float(v) for n, v in zip(names, parts, strict=False)})
        values = {}
        for p in parts:
            key, _, value = p.partition("=")
            key = key.strip()
            if key not in cls.__dataclass_fields__:
                raise ValueError(f"unknown weight {key!r}; weights are {', '.join(cls.__dataclass_fields__)}")
            values[key] = float(value)
        return cls(**values)


@dataclass(frozen=True)
class Toggles:
    """Which constraint families are on."""

    straight: bool = True
    curve: bool = True
    inner: bool = True
    seam: bool = True
    # Cross-panel mirror pairs (left and right pieces congruent, eq. 14), held by
    # linear rows through the reflection fitted after stage 1 (see _symmetry_rows).
    # As refitted targets, they froze the key nodes where stage 1 left them (a
    # flared cuff kept its stage-1 width: 1.0 -> 2.6 mm off its true pattern), so they
    # were off by default; linear, on the corpus (SYM_LIMIT 0.01, built-in
    # templates): 312/416 pairs held, mean truth rms 7.16 -> 7.15 mm, panels within
    # 1.1x libigl ARAP's deviation 219 -> 214/235 (a pair becomes the average of
    # its two sides, one nearer its truth than the other).
    mirror: bool = True
    # Hold also the straight segments that the drape bends by more than STRAIGHT_LIMIT
    # (up to BENT_MAX; otherwise left free and reported), guarded as the lines bent less
    # (BENT_STRETCH_LIMIT).  Right when the template is the garment's own: on the corpus
    # with every garment's specification as its template, 933 of 1025 straight
    # segments held (900 without), panels within 1.1x libigl ARAP's truth deviation
    # 97.4 % as without, mean truth rms 6.94 mm instead of 7.46, D at most 1.96x ARAP's.
    # With the automatically chosen built-in templates, some of which call a curved side
    # straight: 94.5 % of panels within 1.1x as without (94.0), mean truth rms 8.13 mm
    # (8.43 without; 10.75 before BENT_MAX and BENT_RESTART_LIMIT), no garment worse.
    # Off by default all the same: fewer seams held to their length (321 of 538 instead
    # of 344), and a held line can end 0.62 mm off its chord (dress_1001_001's
    # torso_front_right.e0; a third line refit did not help), past the 0.5 mm target.
    bent: bool = False

    def as_dict(self) -> dict:
        return {k: bool(getattr(self, k)) for k in ("straight", "curve", "inner", "seam", "mirror", "bent")}

    @classmethod
    def none(cls) -> Toggles:
        return cls(False, False, False, False, False, False)


@dataclass(eq=False)
class SegmentData:
    name: str
    kind: str
    verts: np.ndarray  # local panel vertex indices, corners included
    n_control: int
    open_edge: bool
    partner: tuple[str, str] | None
    reversed_partner: bool
    ease: float
    cp_offset: int = -1  # first interior control point unknown (curves)
    length: float = 0.0  # 3D length, mm
    lengths: np.ndarray | None = None  # (k,) per-vertex boundary share (mm)
    direction: np.ndarray | None = None  # (2,) template chord in its pattern frame, grain +y
    dart: bool = False  # a leg of a dart opened by flatten.darts (its partner is the other leg)
    split: bool = False  # a part of a template segment cut in two at a dart's mouth
    parent: str | None = None  # the pattern graph's segment this is (a part of); None for a dart's leg


@dataclass(eq=False)
class PanelData:
    name: str
    label: int
    vmap: np.ndarray  # (k,) garment vertex ids
    fmap: np.ndarray  # (p,) garment face ids
    faces: np.ndarray  # (p, 3) local
    V3: np.ndarray  # (k, 3) mm
    offset: int  # first vertex unknown
    area: float  # mm^2
    outer: np.ndarray
    holes: tuple
    segments: list
    grain3: np.ndarray  # (3,) warp direction in 3D
    problems: list = field(default_factory=list)
    # (p,) per face: how much wider the drape is than the pattern around the body
    # (flatten.prior); the rest triangles are that much narrower.  None: no prior.
    narrow: np.ndarray | None = None

    @property
    def n(self) -> int:
        return len(self.vmap)

    @property
    def ref(self) -> float:
        return REF_FRACTION * np.sqrt(self.area)


@dataclass(eq=False)
class System:
    """Everything that does not change with the weights: built once per segmentation.

    ``cache`` is mutable on purpose: factorisations per weight setting and the
    stage-1 fits live there so a warm re-solve skips what it can.
    """

    garment: object
    match: object
    panels: list
    n_vertices: int
    n_unknowns: int
    faces: np.ndarray  # (m, 3) global unknown ids
    face_panel: np.ndarray  # (m,)
    face_weight: np.ndarray  # (m,) area / panel area (0 for degenerate faces)
    area3: np.ndarray  # (m,) mm^2
    G: sp.csr_matrix  # (2m, n_unknowns) gradient operator into each face's rest frame
    rest_up: np.ndarray  # (m, 2) grain direction in each face's rest frame
    inner_pairs: list  # (panel index, [(unknown, unknown, kind)], ...)
    cross_pairs: list
    seam_pairs: list
    problems: list
    cache: dict = field(default_factory=dict)

    def panel_index(self, name: str) -> int:
        for i, p in enumerate(self.panels):
            if p.name == name:
                return i
        raise KeyError(name)


@dataclass(frozen=True)
class SolveStep:
    """One iteration's result: ``uv`` (n_vertices, 2) mm for every panel vertex copy."""

    stage: int
    iteration: int
    uv: np.ndarray
    control: np.ndarray  # (n_control_unknowns, 2)
    energies: dict
    elapsed: float
    final: bool = False
    # On the final step: what the solve held and reported (the system.cache entries of
    # DECISIONS), so a step kept and shown again is reported as it was solved.
    decisions: dict | None = None


# The system.cache entries in which a solve reports problems (lists of messages).
PROBLEMS = ("fit_problems", "sym_problems", "seam_problems", "flip_problems", "outline_problems")
# The system.cache entries a solve leaves for to_pattern: lines held, seams left free,
# symmetry pairs not enforced, problems.
DECISIONS = ("solved_fits", "free_seams", "unenforced_symmetry", *PROBLEMS)


# ------------------------------------------------------------------ prepare
def _rest_frames(V3: np.ndarray, faces: np.ndarray, up: np.ndarray, narrow=None):
    """Per face: (3, 2) gradient coefficients D, area, and the up axis in the rest frame.

    ``narrow``: ((3,) axis, (m,) factors) or None.  The rest triangle is then the 3D
    one made narrower by its factor across the axis (the stretch prior)."""
    p0, p1, p2 = V3[faces[:, 0]], V3[faces[:, 1]], V3[faces[:, 2]]
    e1 = p1 - p0
    l1 = np.linalg.norm(e1, axis=1)
    n = np.cross(e1, p2 - p0)
    area = 0.5 * np.linalg.norm(n, axis=1)
    ok = (l1 > 0) & (area > 0)
    safe_l1 = np.where(ok, l1, 1.0)
    x = e1 / safe_l1[:, None]
    nn = n / np.where(ok, 2 * area, 1.0)[:, None]
    y = np.cross(nn, x)
    q1 = np.column_stack([l1, np.zeros(len(l1))])
    d2 = p2 - p0
    q2 = np.column_stack([np.einsum("ij,ij->i", d2, x), np.einsum("ij,ij->i", d2, y)])
    E = np.stack([q1, q2], axis=2)  # (m, 2, 2) columns q1, q2
    det = E[:, 0, 0] * E[:, 1, 1] - E[:, 0, 1] * E[:, 1, 0]
    det = np.where(ok & (np.abs(det) > 0), det, 1.0)
    Einv = np.empty_like(E)
    Einv[:, 0, 0] = E[:, 1, 1] / det
    Einv[:, 1, 1] = E[:, 0, 0] / det
    Einv[:, 0, 1] = -E[:, 0, 1] / det
    Einv[:, 1, 0] = -E[:, 1, 0] / det
    base = np.array([[-1.0, -1.0], [1.0, 0.0], [0.0, 1.0]])
    D = np.einsum("kj,mjd->mkd", base, Einv)  # (m, 3, 2): J[c, d] = sum_k uv[k, c] D[k, d]
    if narrow is not None:
        axis, factor = narrow
        a = np.column_stack([x @ axis, y @ axis])
        length = np.linalg.norm(a, axis=1)
        # A face lying flat across the axis has no "around": its rest triangle is the 3D
        # one, and faces nearly so are narrowed less (no jump between neighbours).
        flat = length < FLAT_ACROSS_UP
        a = np.where(flat[:, None], [1.0, 0.0], a / np.maximum(length, 1e-300)[:, None])
        factor = 1.0 + (factor - 1.0) * np.clip((length - FLAT_ACROSS_UP) / (2 * FLAT_ACROSS_UP), 0.0, 1.0)
        b = np.column_stack([-a[:, 1], a[:, 0]])
        # Rest edges E' = T E with T = a a^T + b b^T / factor, so D' = D T^-1.
        T_inv = a[:, :, None] * a[:, None, :] + factor[:, None, None] * b[:, :, None] * b[:, None, :]
        D = np.einsum("mkd,mde->mke", D, T_inv)
        area = area / factor
    D[~ok] = 0.0
    up_local = np.column_stack([x @ up, y @ up])
    if narrow is not None:  # the grain in the narrowed frame: T up_local
        up_local = (
            a * np.einsum("md,md->m", a, up_local)[:, None] + b * (np.einsum("md,md->m", b, up_local) / factor)[:, None]
        )
    return D, area, up_local, ok


def _unit2(direction) -> np.ndarray | None:
    """A finite 2D direction as a unit (2,) array, else None."""
    if direction is None:
        return None
    d = np.asarray(direction, dtype=np.float64).reshape(-1)
    norm = float(np.linalg.norm(d)) if d.shape == (2,) else 0.0
    return d / norm if norm > 0 and np.isfinite(norm) else None


def _lscm_init(V3: np.ndarray, faces: np.ndarray, outer: np.ndarray) -> np.ndarray:
    """A conformal starting layout (libigl LSCM, two far boundary points pinned), mirror fixed."""
    import igl

    pts = V3[outer]
    i0 = 0
    i1 = int(np.argmax(np.linalg.norm(pts - pts[i0], axis=1)))
    i0 = int(np.argmax(np.linalg.norm(pts - pts[i1], axis=1)))
    b = np.array([outer[i0], outer[i1]], dtype=np.int64)
    dist = float(np.linalg.norm(V3[b[0]] - V3[b[1]]))
    uv = None
    if b[0] != b[1] and dist > 0:
        try:
            uv, _ = igl.lscm(
                np.ascontiguousarray(V3), np.ascontiguousarray(faces), b, np.array([[0.0, 0.0], [dist, 0.0]])
            )
        except Exception:  # noqa: BLE001 - libigl raises RuntimeError on degenerate input
            uv = None
    if uv is None or not np.all(np.isfinite(uv)) or np.ptp(uv, axis=0).min() <= 0:
        # Fallback: project on the best-fit plane (always finite).
        c = V3 - V3.mean(axis=0)
        _, _, vt = np.linalg.svd(c, full_matrices=False)
        uv = c @ vt[:2].T
    # LSCM may return a mirrored layout: flip it so faces keep their orientation.
    p = uv[faces]
    signed = np.sum(
        (p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1]) - (p[:, 1, 1] - p[:, 0, 1]) * (p[:, 2, 0] - p[:, 0, 0])
    )
    if signed < 0:
        uv = uv * np.array([-1.0, 1.0])
    return np.ascontiguousarray(uv, dtype=np.float64)


def _kind_for(kind: str, n_control: int, n_vertices: int) -> tuple[str, int]:
    """``(kind, control points)`` of a segment over ``n_vertices``: a curve keeps 4 control
    points or more, but no more than its vertices allow, and becomes a line on fewer than
    4 vertices (too few points to carry a spline)."""
    if kind != "curve":
        return kind, 0
    if n_vertices < 4:
        return "straight", 0
    return "curve", min(max(4, int(n_control)), max(4, n_vertices - 1))


def _segment_data(V3: np.ndarray, name: str, kind: str, verts, **fields) -> SegmentData:
    """A segment over local vertices ``verts``, with its 3D length and per-vertex shares."""
    verts = np.asarray(verts, dtype=np.int64)
    d = np.linalg.norm(np.diff(V3[verts], axis=0), axis=1)
    lengths = np.zeros(len(verts))
    lengths[:-1] += 0.5 * d
    lengths[1:] += 0.5 * d
    return SegmentData(
        name=name,
        kind=kind,
        verts=verts,
        length=float(d.sum()),
        lengths=lengths,
        **{"n_control": 0, "open_edge": False, "partner": None, "reversed_partner": False, "ease": 1.0, **fields},
    )


def prepare(
    garment, match=None, true_seams: bool = True, open_darts: bool = True, stretch_prior: bool = True
) -> System:
    """Precompute everything for flattening ``garment`` that does not depend on the weights.

    Parameters
    ----------
    garment : Garment
        With per-face labels.
    match : PSGMatch, optional
        Boundary segments, seams and symmetry; built from the labels alone
        (:func:`garment_studio.flatten.segments.segments_from_labels`) when omitted.
    true_seams : bool
        Move the panel boundaries onto smooth curves along the surface first
        (:mod:`garment_studio.flatten.truing`); ``system.garment`` is then the
        trued garment, which the pattern's metrics and 3D output must use.
    open_darts : bool
        Cut the panels open along the template's darts where the mesh shows them
        (:mod:`garment_studio.flatten.darts`), so the pieces have their wedges; a
        panel's vertex then appears twice in ``vmap`` along a dart's line.
    stretch_prior : bool
        Flatten every panel to rest triangles narrower around the body where the
        mesh shows the drape stretched it (:mod:`garment_studio.flatten.prior`), so
        a waistband stretched around the waist is cut shorter, as its pattern was.

    Returns
    -------
    System
        ``problems`` names every panel or template segment that could not be used.
    """
    if garment is None or getattr(garment, "labels", None) is None:
        raise ValueError("The parameter `garment` must be a labelled Garment")
    check_size(garment)
    if match is None:
        from garment_studio.flatten.segments import segments_from_labels

        match = segments_from_labels(garment)
    problems = list(match.problems)
    # The match may have cleaned stray label pieces: flatten the labels it was built on.
    face_labels = getattr(match, "labels", None)
    face_labels = garment.labels if face_labels is None else np.asarray(face_labels)
    truing = None
    if true_seams:
        from garment_studio.flatten.truing import true_seams as true_garment

        trued = true_garment(garment, face_labels)
        move = np.linalg.norm(trued.vertices - garment.vertices, axis=1) * garment.mm_per_unit
        truing = {"vertices_moved": int(np.count_nonzero(move)), "max_move_mm": float(move.max(initial=0.0))}
        garment = trued
    mm = garment.mm_per_unit
    mean_area = float(np.mean(garment.face_areas)) * mm * mm if garment.n_faces else 1.0
    narrow = None
    if stretch_prior:
        mirror = {int(match.panels[a].label): int(match.panels[b].label) for a, b in _mirror_of(match.panels).items()}
        narrow = horizontal_stretch(garment.vertices, garment.faces, face_labels, garment.up, mirror)

    def build(name, *args):
        panel, why = _panel(garment, name, match.panels[name], face_labels, match, mean_area, *args)
        if panel is not None and narrow is not None:
            panel.narrow = narrow[panel.fmap]
        return panel, why

    built = {name: build(name, open_darts) for name in match.panels}
    if open_darts:
        closing = _darts_that_close(garment, match, [b[0] for b in built.values() if b[0]], mean_area)
        for name, (points, why) in _unmirrored_darts(
            garment, {k: b[0] for k, b in built.items() if b[0]}, closing
        ).items():
            closed, whys = closing.setdefault(name, (set(), []))
            closed |= points
            whys += why
        for name, (closed, why) in closing.items():
            # Only the darts judged open: a panel cut again without the others could
            # offer new lines, which nothing would judge (remeshed pants_2001_001).
            kept = {int(a.verts[-1]) for a, _ in _dart_pairs(built[name][0])} - closed
            built[name] = build(name, True, kept)
            built[name][1].extend(why)
    panels = [b[0] for b in built.values() if b[0] is not None]
    _split_partners(panels)
    system = _system(garment, match, panels, problems + [m for b in built.values() for m in b[1]], mean_area)
    system.cache["truing"] = truing
    # Per piece, its mean narrowing (1: none), for the pattern file.
    system.cache["stretch_prior"] = {p.name: float(np.mean(p.narrow)) for p in system.panels if p.narrow is not None}
    return system


def _panel(garment, name, pb, face_labels, match, mean_area, open_darts=True, only=None):
    """One panel of :func:`prepare`: ``(PanelData or None, problems)``, its darts cut
    open (flatten.darts) unless ``open_darts`` is False; with ``only`` (local vertex
    ids), only the darts ending at those points."""
    from garment_studio.mesh.topology import boundary_loops, classify_panel, submesh

    mm = garment.mm_per_unit
    up = np.asarray(garment.up, dtype=np.float64)
    face_ids = np.flatnonzero(face_labels == pb.label)
    if len(face_ids) == 0:
        return None, [f"panel {name!r}: no faces carry its label; it is not flattened"]
    V3, F, vmap = submesh(garment.vertices * mm, garment.faces, face_ids)
    shape = classify_panel(F)
    if shape.kind in ("closed", "pieces", "empty"):
        what = {
            "closed": "is a closed surface (no boundary to open it along)",
            "pieces": f"is {shape.n_components} separate pieces",
            "empty": "is empty",
        }[shape.kind]
        return None, [f"panel {name!r} {what}; it is not flattened"]
    _, area_f, _, ok = _rest_frames(V3, F, up)
    area = float(area_f[ok].sum())
    if area <= DEGENERATE_AREA * mean_area * max(len(F), 1) or not np.isfinite(area):
        return None, [f"panel {name!r} has zero area; it is not flattened"]
    pdata_problems = []
    n_bad = int(np.sum(~ok | (area_f < DEGENERATE_AREA * mean_area)))
    if n_bad:
        pdata_problems.append(f"panel {name!r}: {n_bad} degenerate triangle(s) ignored by the stretch terms")
    local = {int(g): i for i, g in enumerate(vmap)}
    seg_ids = {s.name: np.asarray([local.get(int(v), -1) for v in s.vertices], dtype=np.int64) for s in pb.segments}
    by_name = {s.name: s for s in pb.segments}
    legs, parents = [], {}
    if open_darts and all(len(v) >= 2 and v.min() >= 0 for v in seg_ids.values()):
        from garment_studio.flatten.darts import open_darts as cut_darts

        darts = [
            (local[d["vertex"]], d["legs"], d["length_mm"])
            for (label, _), d in (getattr(match, "extra", None) or {}).get("dart_mouths", {}).items()
            if label == name and d["vertex"] in local
        ]
        cut = cut_darts(V3, F, seg_ids, darts, only=only)
        F, seg_ids, legs, parents = cut.faces, cut.segments, cut.darts, cut.parents
        V3, vmap = np.vstack([V3, V3[cut.copied]]), np.concatenate([vmap, vmap[cut.copied]])
        for (a, b), why in cut.missing:
            pdata_problems.append(
                f"panel {name!r}: the template's dart ({a}, {b}) "
                + (
                    "has no corner at its mouth (the segments there were merged?)"
                    if why == "corner"
                    else "is not found on the mesh (no welded dart line ending in a point)"
                )
                + "; the piece has no dart there"
            )
    loops = boundary_loops(F)
    outer = loops[0]
    grain3 = np.asarray(pb.grain, dtype=np.float64) if pb.grain is not None else up
    segs = []
    for seg_name, ids in seg_ids.items():
        s = by_name[parents.get(seg_name, seg_name)]
        if len(ids) < 2 or min(ids) < 0:
            pdata_problems.append(
                f"panel {name!r}: segment {s.name!r} runs over vertices outside the panel; it is not constrained"
            )
            continue
        kind, n_ctrl = _kind_for(s.kind if s.kind in ("straight", "curve") else "curve", s.n_control, len(ids))
        segs.append(
            _segment_data(
                V3,
                seg_name,
                kind,
                ids,
                n_control=n_ctrl,
                open_edge=bool(s.open_edge),
                partner=tuple(s.partner) if s.partner else None,
                reversed_partner=bool(s.reversed_partner),
                ease=float(s.ease) if np.isfinite(s.ease) and s.ease > 0 else 1.0,
                # Cut in two at a dart's mouth: neither part is the template's segment,
                # whose direction and symmetry partners are the whole one's.
                direction=None if s.name in parents.values() else _unit2(getattr(s, "direction", None)),
                split=s.name in parents.values(),
                parent=s.name,
            )
        )
        # An opened dart follows the segment before its mouth: two straight legs
        # sewn to each other, so they come out straight and equally long.
        for (first, a), (second, b) in legs:
            if a[0] == ids[-1]:
                for leg, verts, other in ((first, a, second), (second, b, first)):
                    segs.append(
                        _segment_data(
                            V3, leg, "straight", verts, partner=(name, other), reversed_partner=True, dart=True
                        )
                    )
    panel = PanelData(
        name=name,
        label=int(pb.label),
        vmap=vmap,
        fmap=face_ids,
        faces=F,
        V3=V3,
        offset=0,
        area=area,
        outer=outer,
        holes=tuple(loops[1:]),
        segments=segs,
        grain3=grain3,
        problems=pdata_problems,
    )
    return panel, pdata_problems  # the panel's own list: problems added later reach its piece too


def _system(garment, match, panels: list, problems: list, mean_area: float) -> System:
    """The :class:`System` over ``panels`` (their unknowns numbered here, in order):
    the gradient operator and the symmetry and seam correspondences."""
    offset = 0
    for p in panels:
        p.offset = offset
        offset += p.n
    n_vertices = offset
    # Interior control points of every curve, after the vertices.
    n_unknowns = n_vertices
    for p in panels:
        for s in p.segments:
            if s.kind == "curve":
                s.cp_offset = n_unknowns
                n_unknowns += s.n_control - 2

    # Gradient operator over all panels.
    Ds, faces_g, fp, fw, a3, ups = [], [], [], [], [], []
    for i, p in enumerate(panels):
        narrow = None if p.narrow is None else (np.asarray(garment.up, dtype=np.float64), p.narrow)
        D, area_f, up_local, ok = _rest_frames(p.V3, p.faces, p.grain3 / np.linalg.norm(p.grain3), narrow)
        good = ok & (area_f >= DEGENERATE_AREA * mean_area)
        Ds.append(np.where(good[:, None, None], D, 0.0))
        faces_g.append(p.faces + p.offset)
        fp.append(np.full(len(p.faces), i))
        # Shares of the panel's rest area (p.area without a stretch prior), summing to 1.
        fw.append(np.where(good, area_f / max(float(area_f[ok].sum()), 1e-300), 0.0))
        a3.append(area_f)
        ups.append(up_local)
    if panels:
        D = np.concatenate(Ds)
        Fg = np.concatenate(faces_g)
        m = len(Fg)
        rows = (2 * np.arange(m)[:, None, None] + np.arange(2)[None, None, :]).repeat(3, axis=1)  # (m,3,2)
        cols = np.broadcast_to(Fg[:, :, None], (m, 3, 2))
        G = sp.csr_matrix((D.reshape(-1), (rows.reshape(-1), cols.reshape(-1))), shape=(2 * m, n_unknowns))
        face_panel, face_weight, area3, rest_up = (
            np.concatenate(fp),
            np.concatenate(fw),
            np.concatenate(a3),
            np.concatenate(ups),
        )
    else:
        Fg = np.zeros((0, 3), dtype=np.int64)
        G = sp.csr_matrix((0, n_unknowns))
        face_panel = face_weight = area3 = np.zeros(0)
        rest_up = np.zeros((0, 2))
    system = System(
        garment=garment,
        match=match,
        panels=panels,
        n_vertices=n_vertices,
        n_unknowns=n_unknowns,
        faces=Fg,
        face_panel=face_panel,
        face_weight=face_weight,
        area3=area3,
        G=G,
        rest_up=rest_up,
        inner_pairs=[],
        cross_pairs=[],
        seam_pairs=[],
        problems=list(problems),
    )
    _build_pairs(system)
    return system


def _dart_opening(X: np.ndarray, first: SegmentData, second: SegmentData) -> float:
    """Radians the flattened dart opens at its point: the angle from its first leg's
    mouth to its second's, seen from the point, positive where the wedge is open (the
    outline runs counter-clockwise), negative where the legs cross."""
    point = X[first.verts[-1]]
    a, b = X[first.verts[0]] - point, X[second.verts[-1]] - point
    return float(np.arctan2(a[0] * b[1] - a[1] * b[0], a @ b))


def _dart_pairs(p: PanelData):
    legs = [s for s in p.segments if s.dart]
    return list(zip(legs[::2], legs[1::2]))


def _darts_that_close(garment, match, panels: list, mean_area: float) -> dict:
    """``{panel: (closed points, problems)}``: the opened darts that close up again.

    The panels with an opened dart are flattened on their own, stretch and rigidity
    only (as the whole garment would be without constraints: the panels are then
    independent); a dart whose wedge opens by less than DART_MIN_OPENING (its legs
    may even cross) is one the drape has stretched the cloth over, and a wedge
    there makes a piece that cannot be cut.
    """

    darted = [p for p in panels if _dart_pairs(p)]
    if not darted:
        return {}
    X = run(_system(garment, replace(match, symmetric_pairs=()), darted, [], mean_area), Weights(), Toggles.none()).uv
    out = {}
    for p in darted:
        Xp = X[p.offset : p.offset + p.n]
        for first, second in _dart_pairs(p):
            opening = _dart_opening(Xp, first, second)
            if opening < DART_MIN_OPENING:
                points, why = out.setdefault(p.name, (set(), []))
                points.add(int(first.verts[-1]))
                why.append(
                    f"panel {p.name!r}: its dart ({first.name}, {second.name}) closes up when flattened (it opens by "
                    f"{np.degrees(opening):.1f} degrees: the drape stretches the cloth over it); the piece has no dart there"
                )
    return out


def _split_partners(panels: list) -> None:
    """Cut the partner of every sewn segment that darts' mouths cut in parts at the same
    places, so each part is sewn to one part (a seam stitched once, its notches matched)."""
    from garment_studio.flatten.darts import unique_part_name

    by_name = {p.name: p for p in panels}
    for p in panels:
        groups: dict[str, list] = {}
        for seg in p.segments:
            if seg.split and seg.partner:
                groups.setdefault(seg.parent, []).append(seg)
        for mine in groups.values():
            partner = mine[0].partner
            if len(mine) < 2 or any(seg.partner != partner for seg in mine) or partner[0] not in by_name:
                continue
            q = by_name[partner[0]]
            whole = next((t for t in q.segments if t.name == partner[1] and not t.split), None)
            if whole is None:
                continue
            # The mouths' garment vertices, inside the partner.
            mouths = set(p.vmap[[seg.verts[-1] for seg in mine[:-1]]].tolist())
            cuts = [k + 1 for k, g in enumerate(q.vmap[whole.verts[1:-1]].tolist()) if g in mouths]
            if len(cuts) != len(mine) - 1:
                continue
            taken = {t.name for t in q.segments}
            bounds = [0, *cuts, len(whole.verts) - 1]
            parts = []
            for j, (a, b) in enumerate(zip(bounds, bounds[1:])):
                name = unique_part_name(whole.name, taken) if j else whole.name
                taken.add(name)
                verts = whole.verts[a : b + 1]
                kind, n_ctrl = _kind_for(whole.kind, whole.n_control, len(verts))
                parts.append(
                    _segment_data(
                        q.V3,
                        name,
                        kind,
                        verts,
                        n_control=n_ctrl,
                        open_edge=whole.open_edge,
                        reversed_partner=whole.reversed_partner,
                        ease=whole.ease,
                        split=True,
                        parent=whole.name,
                    )
                )
            # Each part of one side is sewn to the part of the other it shares vertices with.
            for seg in mine:
                ours = set(p.vmap[seg.verts].tolist())
                theirs = max(parts, key=lambda t: len(ours & set(q.vmap[t.verts].tolist())))
                seg.partner, theirs.partner = (q.name, theirs.name), (p.name, seg.name)
            i = q.segments.index(whole)
            q.segments[i : i + 1] = parts


def _mirror_of(names) -> dict:
    """{name: the name of its mirror-image panel} among ``names``, matched by canonical
    labels (a file's pant_b_l is pants_back_left, whose mirror is pants_back_right)."""
    from garment_studio.pattern.labels import canonical_label, mirror_label

    by_label = {canonical_label(n, warn=False): n for n in names}
    return {n: by_label[m] for label, n in by_label.items() if (m := mirror_label(label)) in by_label}


def _unmirrored_darts(garment, panels: dict, closing: dict) -> dict:
    """``{panel: (points, problems)}``: the open darts (those not in ``closing``) of a
    left or right panel whose mirror panel opens none at the mirror image of its point
    (within DART_MIRROR_TOLERANCE of the garment's diagonal): a pair of pieces cut as
    mirror images must have the same darts (pants_1004_001's backs: one dart opened on
    the left, none on the right, and the pair no longer mirrored each other)."""
    from garment_studio.segment.features import garment_frame

    V = garment.vertices * garment.mm_per_unit
    right = garment_frame(garment)[0]
    centre = 0.5 * (V.min(axis=0) + V.max(axis=0))
    tolerance = DART_MIRROR_TOLERANCE * float(np.linalg.norm(np.ptp(V, axis=0)))

    def points(p):
        shut = closing.get(p.name, (set(), []))[0]
        return [int(a.verts[-1]) for a, _ in _dart_pairs(p) if int(a.verts[-1]) not in shut]

    out = {}
    mirror = _mirror_of(panels)
    for name, p in panels.items():
        other = panels.get(mirror.get(name, ""))
        if other is None:
            continue
        mine = points(p)
        theirs = other.V3[points(other)]
        for v in mine:
            x = p.V3[v] - centre
            mirrored = centre + x - 2.0 * (x @ right) * right
            if not len(theirs) or np.linalg.norm(theirs - mirrored, axis=1).min() > tolerance:
                shut, why = out.setdefault(name, (set(), []))
                shut.add(v)
                why.append(
                    f"panel {name!r}: a dart opens here but not at its mirror image on {other.name!r}; "
                    "it is closed so the two pieces stay mirror images"
                )
    return out


def _seg_lookup(system: System):
    out = {}
    for i, p in enumerate(system.panels):
        for s in p.segments:
            out[(p.name, s.name)] = (i, s)
    return out


def _key_nodes(p: PanelData, s: SegmentData, with_control: bool) -> list[int]:
    """Unknown ids of a segment's key nodes in order: first corner, control points, last corner."""
    a, b = p.offset + int(s.verts[0]), p.offset + int(s.verts[-1])
    if with_control and s.kind == "curve":
        return [a, *range(s.cp_offset, s.cp_offset + s.n_control - 2), b]
    return [a, b]


def _build_pairs(system: System) -> None:
    """Key-node correspondences of inner symmetry, cross-panel mirrors and seams."""
    lookup = _seg_lookup(system)
    match = system.match
    index = {p.name: i for i, p in enumerate(system.panels)}

    def parts(name):
        # The flattened segments that are the template segment ``name`` or, where darts'
        # mouths cut it, its parts, in outline order.
        i = index.get(name[0])
        return i, [] if i is None else [s for s in system.panels[i].segments if s.parent == name[1]]

    for pair in match.symmetric_pairs:
        (ia, parts_a), (ib, parts_b) = parts(pair.a), parts(pair.b)
        if not parts_a or not parts_b:
            system.problems.append(
                f"symmetry pair {pair.a} / {pair.b} refers to a segment that is not flattened; ignored"
            )
            continue
        if len(parts_a) != len(parts_b):
            system.problems.append(
                f"symmetry pair {pair.a} / {pair.b}: darts' mouths cut the two segments into different numbers "
                "of parts; not enforced"
            )
            continue
        if ia == ib and not pair.inner:
            continue
        # A reflection turns a counter-clockwise outline clockwise, so a mirrored
        # segment runs the other way: a's first corner pairs with b's last, and a's
        # first part (of a segment cut at mirrored dart mouths) with b's last.  (Testing
        # it against the body's sagittal plane fails for a side panel that is
        # symmetric about its own axis.)
        for sa, sb in zip(parts_a, parts_b[::-1], strict=True):
            entry = {"panels": (ia, ib), "a": (ia, sa), "b": (ib, sb), "flip": True, "inner": bool(pair.inner)}
            (system.inner_pairs if ia == ib else system.cross_pairs).append(entry)
    seen = set()
    for i, p in enumerate(system.panels):
        for s in p.segments:
            if s.partner is None or s.partner not in lookup:
                continue
            key = tuple(sorted([(p.name, s.name), s.partner]))
            if key in seen:
                continue
            seen.add(key)
            j, t = lookup[s.partner]
            if j == i and not (s.dart and t.dart):
                continue  # a closed dart: its two sides are the same panel's
            q = system.panels[j]
            # The seam's ends are the first and last vertices the two sides share (at a
            # junction of three or four panels the segments' own corners may differ).
            ga, gb = p.vmap[s.verts], q.vmap[t.verts]
            common = np.flatnonzero(np.isin(ga, gb))
            if len(common) < 2:
                system.problems.append(
                    f"seam {p.name}.{s.name} / {q.name}.{t.name}: the two sides share no edge; not constrained"
                )
                continue
            first, last = int(ga[common[0]]), int(ga[common[-1]])
            pos_b = {int(g): k for k, g in enumerate(gb)}
            ia0, ia1 = int(common[0]), int(common[-1])
            ib0, ib1 = sorted((pos_b[first], pos_b[last]))
            chain_a = p.offset + s.verts[ia0 : ia1 + 1]
            chain_b = q.offset + t.verts[ib0 : ib1 + 1]
            system.seam_pairs.append(
                {"panels": (i, j), "a": (i, s), "b": (j, t), "chains": (chain_a, chain_b), "ease": s.ease}
            )


def _pair_nodes(system: System, entry: dict, with_control: bool):
    (ia, sa), (ib, sb) = entry["a"], entry["b"]
    pa, pb = system.panels[ia], system.panels[ib]
    fits = system.cache.get("fits", {})
    skipped = any("skip" in fits.get((pp.name, ss.name), {}) for pp, ss in ((pa, sa), (pb, sb)))
    use_cp = with_control and sa.kind == sb.kind == "curve" and sa.n_control == sb.n_control and not skipped
    ka = _key_nodes(pa, sa, use_cp)
    kb = _key_nodes(pb, sb, use_cp)
    if entry["flip"]:
        kb = kb[::-1]
    return np.asarray(ka), np.asarray(kb), pa.ref, pb.ref


# ------------------------------------------------------------------- fits
def _chord_fit(pts: np.ndarray, start: np.ndarray, end: np.ndarray):
    """``(t, normal)`` of points on the line from ``start`` to ``end``: each point's
    projection on the chord (0..1, not arc length, so a line row moves vertices
    across the line only) and the unit normal (-chord_y, chord_x) / length; None
    when the chord has no length."""
    chord = end - start
    L2 = float(chord @ chord)
    if not L2 > 0:
        return None
    return np.clip((pts - start) @ chord / L2, 0.0, 1.0), np.array([-chord[1], chord[0]]) / np.sqrt(L2)


def _bend(pts: np.ndarray, normal: np.ndarray) -> float:
    """How far (mm) points stray across the line through the first with unit ``normal``."""
    return float(np.max(np.abs((pts - pts[0]) @ normal)))


def _spline_residual(pts: np.ndarray, n_control: int) -> float:
    """Largest distance (mm) of ``pts`` from their best clamped cubic B-spline of ``n_control`` points."""
    t, knots, P = bspline.fit_with_correction(pts, n_control - 4)
    return float(np.max(np.linalg.norm(bspline.basis_matrix(knots, t) @ P - pts, axis=1)))


def _without_jitter(pts: np.ndarray, measure, raw: float) -> float:
    """``measure(pts)`` (a bend or a spline residual, mm; ``raw`` is its value on
    ``pts``) leaving out the outline's vertex-scale jitter (see JITTER_PASSES):
    measured on ``pts`` smoothed with the ends fixed, but at most half an edge below
    ``raw``, and ``raw`` itself on segments of fewer than JITTER_MIN_VERTICES, where
    smoothing removes shape."""
    if len(pts) < JITTER_MIN_VERTICES:
        return raw
    smooth = np.array(pts, dtype=np.float64)
    for _ in range(JITTER_PASSES):
        smooth[1:-1] = 0.5 * smooth[1:-1] + 0.25 * (smooth[:-2] + smooth[2:])
    edge = float(np.median(np.linalg.norm(np.diff(pts, axis=0), axis=1)))
    # Smoothing may raise a spline residual a little: never judge above the raw figure.
    return min(raw, max(measure(smooth), raw - 0.5 * edge))


def _fit_segments(system: System, X: np.ndarray, hold_bent: bool = False) -> dict:
    """Chord parameters, knots and starting control points of every segment from layout ``X``.

    Straight segments bent by more than STRAIGHT_LIMIT are marked ``skip`` (left
    free) unless ``hold_bent`` (see ``Toggles.bent``), those bent by more than
    BENT_MAX always; those bent by more than BENT_GUARD_FROM are marked ``guarded``
    (see _release_costly_bent)."""
    fits = {}
    for p in system.panels:
        for s in p.segments:
            pts = X[p.offset + s.verts]
            if s.kind == "curve":
                t, knots, P = bspline.fit_with_correction(pts, s.n_control - 4)
                fit = {"t": t, "knots": knots, "P": P}
                arc = float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))
                # Whether the spline can follow the outline is judged without its
                # jitter; the fit held is the one to the raw outline.
                raw = float(np.max(np.linalg.norm(bspline.basis_matrix(knots, t) @ P - pts, axis=1)))
                res = _without_jitter(pts, lambda q, n=s.n_control: _spline_residual(q, n), raw)
                if raw > CURVE_LIMIT * arc >= res:
                    # Held for want of jitter only: the stretch guard checks what it costs.
                    fit["guarded"] = f"is meant to be a smooth curve but strays {raw:.1f} mm from its spline"
                if res > CURVE_LIMIT * arc:
                    # Its control points cannot follow this outline (a corner inside the
                    # segment, or too few control points): forcing it would fold the piece.
                    fit["skip"] = (
                        f"panel {p.name!r}: curve {s.name!r} is {res:.1f} mm away from its best {s.n_control}-point "
                        "spline after flattening (a corner inside it?); it is not smoothed"
                    )
                fits[(p.name, s.name)] = fit
            else:
                line = _chord_fit(pts, pts[0], pts[-1])
                fit = {"t": bspline.chord_parameters(pts) if line is None else line[0]}
                if line is not None:
                    nrm = fit["normal"] = line[1]
                    length = float(np.linalg.norm(pts[-1] - pts[0]))
                    raw_bend = _bend(pts, nrm)
                    bend = _without_jitter(pts, lambda q, nrm=nrm: _bend(q, nrm), raw_bend)
                    if bend > BENT_MAX * length:
                        fit["skip"] = (
                            f"panel {p.name!r}: segment {s.name!r} is meant to be straight but bends by "
                            f"{bend:.1f} mm ({100 * bend / length:.1f} % of its length) after flattening, too far "
                            "for a straight line (a curve the template calls straight?); it is not straightened"
                        )
                        fits[(p.name, s.name)] = fit
                        continue
                    # A dart's legs are always held (straight, equally long): a piece is cut
                    # with its dart's legs straight, whatever the drape did around them.
                    if s.dart:
                        fits[(p.name, s.name)] = fit
                        continue
                    # The stretch guard checks what holding the line costs, so it takes
                    # the raw bend: jitter it straightens costs stretch too.
                    if raw_bend > BENT_GUARD_FROM * length:
                        fit["guarded"] = (
                            f"is meant to be straight but the drape bends it by {raw_bend:.1f} mm "
                            f"({100 * raw_bend / length:.1f} % of its length)"
                        )
                    if bend > STRAIGHT_LIMIT * length:
                        # The drape curves this line (see STRAIGHT_LIMIT): forcing it
                        # pulls the piece off its true shape.  Leave it free and say so.
                        fit["bent"] = (
                            f"panel {p.name!r}: segment {s.name!r} is meant to be straight but bends by "
                            f"{bend:.1f} mm ({100 * bend / length:.1f} % of its length) after flattening "
                            "(the drape curves it, or a corner is off); it is not straightened "
                            "(straighten bent lines to hold it)"
                        )
                fits[(p.name, s.name)] = fit
    fits = _hold_bent(fits, hold_bent)
    # Mirrored curves share one knot vector, so their control points correspond.
    for e in system.inner_pairs + system.cross_pairs:
        (ia, sa), (ib, sb) = e["a"], e["b"]
        if not (sa.kind == sb.kind == "curve" and sa.n_control == sb.n_control):
            continue
        pa, pb = system.panels[ia], system.panels[ib]
        fa, fb = fits[(pa.name, sa.name)], fits[(pb.name, sb.name)]
        knots = 0.5 * (fa["knots"] + (1.0 - fb["knots"][::-1] if e["flip"] else fb["knots"]))
        fa["knots"] = knots
        fb["knots"] = 1.0 - knots[::-1] if e["flip"] else knots.copy()
        for pp, ss, ff in ((pa, sa, fa), (pb, sb, fb)):
            pts = X[pp.offset + ss.verts]
            ff["P"] = bspline.fit_clamped(pts, ff["t"], ff["knots"])
            for _ in range(2):
                ff["t"] = bspline.project_parameters(pts, ff["knots"], ff["P"], ff["t"])
                ff["P"] = bspline.fit_clamped(pts, ff["t"], ff["knots"])
    return fits


def _hold_bent(fits: dict, hold: bool) -> dict:
    """``fits`` with the bent straight lines (marked ``bent`` by _fit_segments) held or left free (``skip``)."""
    out = {}
    for key, fit in fits.items():
        if "bent" in fit:
            fit = {k: v for k, v in fit.items() if k != "skip"}
            if not hold:
                fit["skip"] = fit["bent"]
        out[key] = fit
    return out


def _held_seam_neighbours(system: System) -> dict[int, set[int]]:
    """Panel index -> the other panels sewn to it by seams whose length is held (this
    solve's seams, see _seam_length_rows): only those pass a side's length on."""
    free = system.cache.get("free_seams", set())
    out: dict[int, set[int]] = {i: set() for i in range(len(system.panels))}
    for e in system.seam_pairs:
        ia, ib = e["panels"]
        if ia != ib and (system.panels[ia].name, e["a"][1].name) not in free:
            out[ia].add(ib)
            out[ib].add(ia)
    return out


def _kind_on(kind: str, toggles: Toggles | None) -> bool:
    """Whether ``toggles`` hold segments of ``kind`` (None: all on)."""
    return toggles is None or (toggles.curve if kind == "curve" else toggles.straight)


def _release_costly_bent(
    system: System,
    fits: dict,
    stage1: np.ndarray,
    Z: np.ndarray,
    sewn: dict[int, set[int]],
    toggles: Toggles | None = None,
) -> tuple[dict, set[int]] | None:
    """``fits`` with held ``guarded`` lines left free where a panel's stretch D in layout
    ``Z`` rose past BENT_STRETCH_LIMIT times its D in the stage-1 layout ``stage1`` (None
    when no panel's did), with the panels to restart from ``stage1``: those whose D rose
    past BENT_RESTART_LIMIT times, and the panels whose lines they released.  Measured
    are the panels that hold such lines and those sewn (``sewn``: see
    _held_seam_neighbours) to a held line bent past STRAIGHT_LIMIT.

    For each panel over the limit one group goes per round (see solve, at most three):
    its own lines bent past STRAIGHT_LIMIT (Toggles.bent), else such lines of the panels
    sewn to it (a held seam passes a straightened side's new length on: on a warm re-solve of
    tshirt_1001_001 the back's straightened sides stretched the front from 1.3x to 2.0x
    its stage-1 D), else its other guarded lines.  Before the sewn panels' lines were
    released, turning the toggle on in a warm re-solve freed a line the default holds
    on 2 of the 9 corpus t-shirts; now on none.
    """
    D_before, D_after = _rest_stretch_D(system, stage1), _rest_stretch_D(system, Z)

    def held_lines(p):
        # Only what this solve holds: a curve is not held with the curve toggle off.
        return {
            s.name: f
            for s in p.segments
            if (f := fits[(p.name, s.name)]).get("guarded") and "skip" not in f and _kind_on(s.kind, toggles)
        }

    held_of = [held_lines(p) for p in system.panels]
    bent_of = [{k: f for k, f in held.items() if "bent" in f} for held in held_of]
    out = dict(fits)
    released = False
    restart: set[int] = set()
    for i, p in enumerate(system.panels):
        held, own_bent = held_of[i], bent_of[i]
        # All of a sewn neighbour's bent lines, not only those on the shared seam: a line
        # straightened elsewhere reshapes the neighbour and so its seam sides (releasing
        # only the seam's own lines left the 2 t-shirts below losing a default line again).
        neighbours_bent = [(j, bent_of[j]) for j in sorted(sewn.get(i, set())) if bent_of[j]]
        if not held and not neighbours_bent:
            continue
        before, after = D_before[i], D_after[i]
        if not after > BENT_STRETCH_LIMIT * max(before, 1e-3):
            continue
        release = [(i, own_bent)] if own_bent else neighbours_bent or [(i, held)]
        released = True
        if after > BENT_RESTART_LIMIT * max(before, 1e-3):
            restart.update([i, *(j for j, _ in release)])
        for j, lines in release:
            q = system.panels[j]
            for name, fit in lines.items():
                # Without "bent", _hold_bent leaves it free on warm re-solves too.
                out[(q.name, name)] = {k: v for k, v in fit.items() if k not in ("bent", "guarded")} | {
                    "skip": f"panel {q.name!r}: segment {name!r} {fit['guarded']}; holding it raised the stretch D "
                    f"of panel {p.name!r} from {before:.4f} to {after:.4f}, so it is left free"
                }
    return (out, restart) if released else None


def _refit_lines(system: System, fits: dict, Z: np.ndarray) -> dict | None:
    """``fits`` with the held straight lines' normals and parameters refitted on layout ``Z``
    (None when every held line is within LINE_REFIT_TOL of its chord already).

    A line row holds its vertices across the line's stage-1 direction only; as
    stage 2 straightens a bent side its chord turns, and vertices sliding along
    the old direction then leave the new chord (up to 1.9 mm on the corpus with
    every straight line held).  Refits in stage 2 remove that (see LINE_REFITS).
    """
    out = dict(fits)
    worst = 0.0
    for p in system.panels:
        for s in p.segments:
            fit = fits[(p.name, s.name)]
            if s.kind == "curve" or "skip" in fit or "normal" not in fit:
                continue
            pts = Z[p.offset + s.verts]
            line = _chord_fit(pts, pts[0], pts[-1])
            if line is None:
                continue
            t, nrm = line
            worst = max(worst, _bend(pts, nrm))
            out[(p.name, s.name)] = {**fit, "t": t, "normal": nrm}
    return out if worst > LINE_REFIT_TOL else None


def _hold_pinned_lines(system: System, fits: dict, Z: np.ndarray, pin_ids: np.ndarray, pin_targets: np.ndarray):
    """``fits`` with every straight segment between two pinned corners held on the line
    between the pins, unless it bends by more than PIN_LINE_LIMIT in ``Z``.

    A user who drags a corner has fixed the piece's corners (see
    :func:`garment_studio.flatten.edits.pins_after_drag`): a straight segment
    between two of them is then a straight line between two fixed points, even
    where stage 1 or the stretch guard left it free (left free it bent further as
    the drag pulled the piece: 5.9 mm where it had bent 1.0); but one the drag
    finds bent past PIN_LINE_LIMIT stays free (forcing it took an arched waistband
    from D 0.003 to 7 under a 15 mm drag).  The line's normal comes from the pin
    targets, not from stage 1, so a line the drag turns stays straight too.  Returns the new fits (the
    cached ones are not changed) and a hashable record of the lines held.
    """
    target = {int(k): pin_targets[i] for i, k in enumerate(pin_ids)}
    out = dict(fits)
    held = []
    for p in system.panels:
        for s in p.segments:
            a, b = p.offset + int(s.verts[0]), p.offset + int(s.verts[-1])
            if s.kind != "straight" or a not in target or b not in target or len(s.verts) < 3:
                continue
            pts = Z[p.offset + s.verts]
            line = _chord_fit(pts, target[a], target[b])
            if line is None:
                continue
            own = _chord_fit(pts, pts[0], pts[-1])
            if own is not None:
                bend = _without_jitter(pts, lambda q, nrm=own[1]: _bend(q, nrm), _bend(pts, own[1]))
                if bend > PIN_LINE_LIMIT * np.linalg.norm(pts[-1] - pts[0]):
                    continue
            t, normal = line
            out[(p.name, s.name)] = {"t": t, "normal": normal, "pinned": True}
            held.append((p.name, s.name, normal.tobytes(), t.tobytes()))
    return out, tuple(held)


# -------------------------------------------------------------- assembly
def _arap_matrix(system: System) -> sp.csr_matrix:
    W = sp.diags(np.repeat(system.face_weight, 2))
    return (system.G.T @ W @ system.G).tocsr()


def _constraint_rows(system: System, weights: Weights, toggles: Toggles, fits: dict):
    """Sparse (r, n_unknowns) rows with target 0 (lines, splines) and their weights; dense smoothing blocks."""
    rows, cols, vals, w = [], [], [], []
    nrows, ncols, nvals, nw = [], [], [], []
    r = nr = 0
    smooth = []
    for p in system.panels:
        ref2 = p.ref**2
        for s in p.segments:
            fit = fits[(p.name, s.name)]
            L = max(s.length, 1e-12)
            a, b = p.offset + int(s.verts[0]), p.offset + int(s.verts[-1])
            inner = np.arange(1, len(s.verts) - 1)
            if len(inner) == 0:
                continue
            if s.kind == "straight" and toggles.straight and "skip" not in fit:
                t = fit["t"][inner]
                nrm = fit.get("normal")
                for i, ti in zip(inner, t, strict=True):
                    wi = weights.boundary * s.lengths[i] / (L * ref2)
                    if nrm is not None:
                        # Across the line only (u and v coupled through the stage-1
                        # normal): the vertices may slide along it, so the line does not
                        # also pin the stage-1 spacing of its vertices.
                        for d in (0, 1):
                            base = d * system.n_unknowns
                            nrows += [nr, nr, nr]
                            ncols += [base + p.offset + int(s.verts[i]), base + a, base + b]
                            nvals += [nrm[d], -(1 - ti) * nrm[d], -ti * nrm[d]]
                        nw.append(wi)
                        nr += 1
                        continue
                    rows += [r, r, r]
                    cols += [p.offset + int(s.verts[i]), a, b]
                    vals += [1.0, -(1 - ti), -ti]
                    w.append(wi)
                    r += 1
            elif s.kind == "curve" and toggles.curve and "skip" not in fit:
                N = bspline.basis_matrix(fit["knots"], fit["t"])
                ids = [a, *range(s.cp_offset, s.cp_offset + s.n_control - 2), b]
                for i in inner:
                    nz = np.flatnonzero(np.abs(N[i]) > 1e-14)
                    rows += [r] * (1 + len(nz))
                    cols += [p.offset + int(s.verts[i])] + [ids[j] for j in nz]
                    vals += [1.0] + [-float(N[i, j]) for j in nz]
                    w.append(weights.boundary * s.lengths[i] / (L * ref2))
                    r += 1
                G1 = bspline.derivative_gram(fit["knots"], 1)
                G2 = bspline.derivative_gram(fit["knots"], 2)
                smooth.append(
                    (np.asarray(ids), weights.boundary * SMOOTH_SCALE * (weights.alpha * G1 + weights.beta * G2) / L**2)
                )
    C = sp.csr_matrix((vals, (rows, cols)), shape=(r, system.n_unknowns))
    Cn = sp.csr_matrix((nvals, (nrows, ncols)), shape=(nr, 2 * system.n_unknowns))
    return C, np.asarray(w, dtype=np.float64), smooth, Cn, np.asarray(nw, dtype=np.float64)


def _consistent_pairs(system: System, entries: list, with_cp: bool, kind: str, X: np.ndarray | None):
    """The pairs of a group whose key nodes the group's best reflection maps within SYM_LIMIT.

    A template pair that the draped panel does not show (a wrong match, or a
    panel that is not symmetric) would fold the piece in half; it is left out
    and reported.
    """
    nodes = [_pair_nodes(system, e, with_cp) for e in entries]
    if X is None or not nodes:
        return entries, nodes, []
    dropped = []
    for _ in range(2):
        A = np.concatenate([n[0] for n in nodes])
        B = np.concatenate([n[1] for n in nodes])
        if kind == "inner":
            c, nrm = _reflect_fit(X[A], X[B])
            mapped = {
                id(e): X[kb] - 2 * ((X[kb] - c) @ nrm)[:, None] * nrm
                for e, (_, kb, _, _) in zip(entries, nodes, strict=True)
            }
        else:
            Q, ca, cb = _procrustes(X[A], X[B], reflect=True)
            mapped = {id(e): ca + (X[kb] - cb) @ Q.T for e, (_, kb, _, _) in zip(entries, nodes, strict=True)}
        keep_e, keep_n = [], []
        for e, nd in zip(entries, nodes, strict=True):
            ia, ib = e["panels"]
            size = np.sqrt(min(system.panels[ia].area, system.panels[ib].area))
            err = float(np.max(np.linalg.norm(X[nd[0]] - mapped[id(e)], axis=1)))
            if err <= SYM_LIMIT * size:
                keep_e.append(e)
                keep_n.append(nd)
            else:
                (pa, sa), (pb, sb) = e["a"], e["b"]
                system.cache.setdefault("unenforced_symmetry", set()).add(
                    ((system.panels[pa].name, sa.name), (system.panels[pb].name, sb.name))
                )
                dropped.append(
                    f"symmetry {system.panels[pa].name}.{sa.name} / {system.panels[pb].name}.{sb.name}: the draped "
                    f"panels are {err:.1f} mm away from mirroring each other there; not enforced"
                )
        if len(keep_e) == len(entries):
            break
        entries, nodes = keep_e, keep_n
        if not entries:
            break
    return entries, nodes, dropped


def _held_symmetry_rows(system: System, weights: Weights, toggles: Toggles, pinned_panels=frozenset()):
    """The linear rows of inner and mirror symmetry (see :func:`_symmetry_rows`), with weights.

    A panel with pinned vertices (``pinned_panels``) is not held to its own mirror
    symmetry, nor to its mirror piece: a corner dragged away from its mirror image
    breaks it on purpose, and the refitted axis fighting the pins made the skirt
    sample's waistbands diverge (with seam lengths held); the reflection between two
    pieces is fitted before the drag (a piece turned by its pins bent its partner).
    """
    with_cp = toggles.curve
    X = system.cache.get("fit_layout")
    dropped: list[str] = []
    system.cache["unenforced_symmetry"] = set()
    by_group: dict[tuple, list] = {}
    for kind, on, pairs in (
        ("inner", toggles.inner, system.inner_pairs),
        ("mirror", toggles.mirror, system.cross_pairs),
    ):
        for e in pairs if on and weights.sym > 0 else ():
            if set(e["panels"]) & set(pinned_panels):
                (pa, sa), (pb, sb) = e["a"], e["b"]
                names = ((system.panels[pa].name, sa.name), (system.panels[pb].name, sb.name))
                system.cache["unenforced_symmetry"].add(names)
                dropped.append(
                    f"symmetry {names[0][0]}.{names[0][1]} / {names[1][0]}.{names[1][1]}: the "
                    f"{'panel has' if kind == 'inner' else 'pieces have'} pinned corners; not enforced"
                )
                continue
            by_group.setdefault((kind, e["panels"]), []).append(e)
    linear: list[tuple] = []  # (A ids, B ids, Q, axis normal, row weight): see _symmetry_rows
    for (kind, (ia, ib)), entries in by_group.items() if X is not None else ():
        entries, nodes, why = _consistent_pairs(system, entries, with_cp, kind, X)
        dropped += why
        if not entries:
            continue
        A = np.concatenate([n[0] for n in nodes])
        B = np.concatenate([n[1] for n in nodes])
        ref2 = min(system.panels[ia].ref, system.panels[ib].ref) ** 2
        # The reflection is fitted on the stage-1 layout (see SYM_LINEAR_STIFFNESS).
        if kind == "inner":
            Q, normal = None, _reflect_fit(X[A], X[B])[1]
        else:
            Q, normal = _procrustes(X[A], X[B], reflect=True)[0], None
        linear.append((A, B, Q, normal, weights.sym * SYM_LINEAR_STIFFNESS / (ref2 * len(A))))
    system.cache["sym_problems"] = dropped
    return _symmetry_rows(system, linear)


def _symmetry_rows(system: System, groups: list) -> tuple[sp.csr_matrix, np.ndarray]:
    """(r, 2 n_unknowns) rows, target 0, that map each group's key nodes B onto A, and their weights.

    ``groups`` holds ``(A ids, B ids, Q, axis normal, row weight)``, the reflection
    fixed after stage 1 given by one of the two.  Inner symmetry (unit ``normal``,
    tangent ``t``; Q None): ``A_k`` is the mirror image of ``B_k`` through some axis
    ``n . x = d`` exactly when ``t . (A_k - B_k) = 0`` for every pair and
    ``n . (A_k + B_k)`` (= 2 d) is the same for every pair, whatever ``d``.  A mirror
    pair (normal None; ``Q`` the (2, 2) reflection and turn between the two pieces):
    ``A_k = Q B_k + c`` for one ``c``
    exactly when ``A_k - A_0 = Q (B_k - B_0)`` for every ``k``, wherever the pieces
    lie.  Linear rows: refitted targets froze the key nodes where they were (see
    SYM_LINEAR_STIFFNESS).
    """
    n = system.n_unknowns
    rows, cols, vals, w = [], [], [], []

    def row(ids, coefficients, weight):
        rows.extend([len(w)] * len(ids))
        cols.extend(ids)
        vals.extend(coefficients)
        w.append(weight)

    for A, B, Q, normal, weight in groups:
        pairs = list(dict.fromkeys(zip(np.asarray(A).tolist(), np.asarray(B).tolist(), strict=True)))
        a0, b0 = pairs[0]
        if normal is not None:
            t0, t1 = -normal[1], normal[0]
            n0, n1 = normal
            for k, (a, b) in enumerate(pairs):
                row([a, b, n + a, n + b], [t0, -t0, t1, -t1], weight)
                if k:
                    row([a, b, a0, b0, n + a, n + b, n + a0, n + b0], [n0, n0, -n0, -n0, n1, n1, -n1, -n1], weight)
        else:
            for a, b in pairs[1:]:
                for d in (0, 1):
                    row(
                        [d * n + a, d * n + a0, b, b0, n + b, n + b0],
                        [1.0, -1.0, -Q[d, 0], Q[d, 0], -Q[d, 1], Q[d, 1]],
                        weight,
                    )
    return sp.csr_matrix((vals, (rows, cols)), shape=(len(w), 2 * n)), np.asarray(w, dtype=np.float64)


def _pins(system: System, pinned=()):
    """One gauge vertex per panel (translation), held at its current place by a proximal term.

    A panel with user pins (``pinned``: vertex unknowns) has no gauge: its pins hold it.
    """
    held = set(_pinned_panels(system, pinned))
    return np.array([p.offset + int(p.outer[0]) for i, p in enumerate(system.panels) if i not in held], dtype=np.int64)


def _pinned_panels(system: System, pinned) -> np.ndarray:
    """Panel index of every vertex unknown in ``pinned``."""
    offsets = np.array([p.offset for p in system.panels], dtype=np.int64)
    return np.searchsorted(offsets, np.asarray(pinned, dtype=np.int64), side="right") - 1


def _panel_unknowns(p: PanelData) -> np.ndarray:
    """A panel's vertex unknowns and its curves' interior control points."""
    ids = [np.arange(p.offset, p.offset + p.n)]
    ids += [np.arange(s.cp_offset, s.cp_offset + s.n_control - 2) for s in p.segments if s.kind == "curve"]
    return np.concatenate(ids)


def _check_pins(system: System, pins) -> tuple[np.ndarray, np.ndarray]:
    """``pins`` ({vertex unknown: (u, v) mm}) as sorted ids and (k, 2) targets; validated."""
    if not pins:
        return np.zeros(0, dtype=np.int64), np.zeros((0, 2))
    ids = np.array(sorted(int(k) for k in pins), dtype=np.int64)
    if ids[0] < 0 or ids[-1] >= system.n_vertices:
        raise ValueError(f"The parameter `pins` must key panel vertices 0..{system.n_vertices - 1}, got {ids.tolist()}")
    targets = np.array([pins[int(k)] for k in ids], dtype=np.float64).reshape(len(ids), 2)
    if not np.all(np.isfinite(targets)):
        raise ValueError("The parameter `pins` must map to finite (u, v) millimetres")
    return ids, targets


def _align_pinned(system: System, Z: np.ndarray, ids: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Move each pinned panel rigidly so its pins sit as near their targets as a rigid motion allows.

    On a cold start the panel comes from LSCM wherever it lands; pulling it from
    there by its pins alone would tear it across the layout.
    """
    Z = Z.copy()
    owner = _pinned_panels(system, ids)
    for i in np.unique(owner):
        sel = owner == i
        block = _panel_unknowns(system.panels[i])
        A, B = targets[sel], Z[ids[sel]]
        if len(A) == 1:
            Z[block] += A[0] - B[0]
            continue
        Q, ca, cb = _procrustes(A, B, reflect=False)
        Z[block] = ca + (Z[block] - cb) @ Q.T
    return Z


def _tangents(
    system: System, fits: dict, p: PanelData, s: SegmentData, X: np.ndarray, toggles: Toggles, Z=None
) -> np.ndarray:
    """(k-1, 2) unit directions of a segment's edges where the solve will put them.

    On its line or spline when that constraint holds the segment (the length is
    then measured along the smooth curve), else along the stage-1 polyline
    itself, lightly smoothed (measuring a free, bent segment along its chord
    would undercount its length).
    """
    fit = fits[(p.name, s.name)]
    pts = X[p.offset + s.verts]
    held = "skip" not in fit and (toggles.curve if s.kind == "curve" else toggles.straight)
    if held and s.kind == "curve":
        tm = 0.5 * (fit["t"][1:] + fit["t"][:-1])
        d = bspline.basis_matrix(fit["knots"], tm, 1) @ fit["P"]
    elif held:
        # Along the held line: its normal is (-chord_y, chord_x) / length (see _chord_fit).
        nrm = fit.get("normal")
        chord = pts[-1] - pts[0] if nrm is None else np.array([nrm[1], -nrm[0]])
        d = np.repeat(chord[None], len(pts) - 1, axis=0)
    else:
        e = np.diff((Z if Z is not None else X)[p.offset + s.verts], axis=0)
        e = e / np.maximum(np.linalg.norm(e, axis=1, keepdims=True), 1e-300)
        pad = np.vstack([e[:1], e, e[-1:]])
        d = pad[:-2] + 2 * pad[1:-1] + pad[2:]
    norm = np.linalg.norm(d, axis=1, keepdims=True)
    edges = np.diff(pts, axis=0)
    return np.where(
        norm > 0,
        d / np.where(norm > 0, norm, 1.0),
        edges / np.maximum(np.linalg.norm(edges, axis=1, keepdims=True), 1e-300),
    )


def _seam_length_rows(
    system: System, weights: Weights, fits: dict, toggles: Toggles, Z=None, pinned_panels=(), reuse: bool = False
):
    """(r, 2n) rows ``length_a - ease * length_b`` linearised along the fitted tangents, and weights.

    Seams of panels with pinned vertices (``pinned_panels``) are left free: the pins
    set that side's length where the user put its corners, and a length row that
    cannot close its gap pushed vertices along the seam (folds 60 mm from a corner
    dragged 15 mm on the skirt sample) or, retargeted, diverged.

    ``reuse``: hold the seams the last cold solve decided to hold (a warm re-solve
    keeps them, whatever its start's lengths now).
    """
    X = system.cache.get("fit_layout")
    decided = system.cache.get("seam_decision") if reuse else None
    note_of: dict = {}
    if X is None or not system.seam_pairs:
        return None, None
    n = system.n_unknowns
    rows, cols, vals, w = [], [], [], []
    seams = []
    notes = []
    free = set()
    # Which seams to hold is decided on the latest layout: once the lines are straight
    # a side may have taken its true length, away from its partner's (see SEAM_LATE).
    Xl = X if Z is None else Z
    for e in system.seam_pairs:
        ca, cb = e["chains"]
        la = float(np.linalg.norm(np.diff(Xl[ca], axis=0), axis=1).sum())
        lb = float(np.linalg.norm(np.diff(Xl[cb], axis=0), axis=1).sum())
        name = f"{system.panels[e['panels'][0]].name}.{e['a'][1].name} / {system.panels[e['panels'][1]].name}.{e['b'][1].name}"
        key = (system.panels[e["panels"][0]].name, e["a"][1].name)
        if set(e["panels"]) & set(pinned_panels):
            free.add(key)
            notes.append(f"seam {name}: a side has pinned corners, its length is left free")
        elif abs(e["ease"] - 1.0) > MAX_EASE:
            free.add(key)
            notes.append(f"seam {name}: eased {e['ease']:.3f} (gathered), its length is left free")
        elif decided is not None and key not in decided:
            free.add(key)
            why = system.cache.get("seam_decision_notes", {}).get(key)
            notes.append(why or f"seam {name}: left free by the solve this one starts from")
        elif (
            decided is None
            and not e["a"][1].dart  # a dart's legs are sewn to each other: never gathered
            and (lb <= 0 or (abs(la / lb / e["ease"] - 1.0) > MAX_EASE and abs(la - e["ease"] * lb) > SEAM_FREE_MM))
        ):
            free.add(key)
            # The flattening already makes the sides differ far more than the template's
            # ease: the seam is gathered or eased in truth (the welded 3D mesh hides it).
            notes.append(
                f"seam {name}: the flattened sides differ by {la - lb:+.0f} mm, more than the template's ease "
                f"{e['ease']:.3f} allows (gathered?); its length is left free"
            )
        else:
            seams.append(e)
        if key in free and notes:
            note_of[key] = notes[-1]
    system.cache["seam_problems"] = notes
    system.cache["free_seams"] = free
    system.cache["held_seams"] = [(e["chains"][0], e["chains"][1], float(e["ease"])) for e in seams]
    if decided is None:
        system.cache["seam_decision"] = {(system.panels[e["panels"][0]].name, e["a"][1].name) for e in seams}
        system.cache["seam_decision_notes"] = note_of
    if not seams:
        return None, None
    for r, e in enumerate(seams):
        (ia, sa), (ib, sb) = e["a"], e["b"]
        pa, pb = system.panels[ia], system.panels[ib]
        for (pp, ss, chain), sign in (((pa, sa, e["chains"][0]), 1.0), ((pb, sb, e["chains"][1]), -e["ease"])):
            tau = _tangents(system, fits, pp, ss, X, toggles, Z)
            # Which edges of the segment the chain covers.
            local = chain - pp.offset
            pos = {int(v): k for k, v in enumerate(ss.verts)}
            k0 = min(pos[int(local[0])], pos[int(local[-1])])
            k1 = max(pos[int(local[0])], pos[int(local[-1])])
            for k in range(k0, k1):
                t = tau[k]
                # length ~ sum_e tau_e . (x_{e+1} - x_e)
                for v, sgn in ((ss.verts[k + 1], 1.0), (ss.verts[k], -1.0)):
                    rows += [r, r]
                    cols += [pp.offset + int(v), n + pp.offset + int(v)]
                    vals += [sign * sgn * t[0], sign * sgn * t[1]]
        w.append(weights.sym * SEAM_LENGTH_SCALE / (0.5 * (pa.area + pb.area)))
    C = sp.csr_matrix((vals, (rows, cols)), shape=(len(seams), 2 * n))
    return C, np.asarray(w)


class _Factor:
    """A factorised global matrix plus the pieces needed for its right-hand side."""

    def __init__(self, system: System, weights: Weights, toggles: Toggles, fits: dict | None, stage: int, pinned=()):
        from scipy.sparse.linalg import splu

        t0 = time.perf_counter()
        L = _arap_matrix(system)
        K = (_ws(weights) + weights.rigid) * L
        diag_scale = np.zeros(len(system.panels))
        dL = L.diagonal()
        for i, p in enumerate(system.panels):
            diag_scale[i] = dL[p.offset : p.offset + p.n].mean() if p.n else 1.0
        self.pins = _pins(system, pinned)
        self.pin_w = (_ws(weights) + weights.rigid) * diag_scale[_pinned_panels(system, self.pins)]
        # User pins (corners dragged in the editor): their targets enter the right-hand side.
        self.user_pins = np.asarray(pinned, dtype=np.int64)
        self.pinned_panels = frozenset(_pinned_panels(system, self.user_pins).tolist())
        self.user_pin_w = (
            PIN_STIFFNESS * (_ws(weights) + weights.rigid) * diag_scale[_pinned_panels(system, self.user_pins)]
        )
        # Proximal terms: the pins (gauge) and a tiny one on every unknown, so vertices
        # touched only by degenerate faces and unused control points stay put instead of
        # making the matrix singular.
        prox = np.full(
            system.n_unknowns,
            1e-9 * (_ws(weights) + weights.rigid) * float(np.mean(diag_scale) if len(diag_scale) else 1.0),
        )
        prox[self.pins] += self.pin_w
        prox[self.user_pins] += self.user_pin_w
        self.C = None
        self.smooth = []
        self.Csym, self.wsym = None, None
        self.sym_cache = None  # which symmetry pairs Csym holds
        if stage == 2 and fits is not None:
            C, wc, smooth, Cn, wn = _constraint_rows(system, weights, toggles, fits)
            if C.shape[0]:
                K = K + C.T @ sp.diags(wc) @ C
            if smooth:
                bi = np.concatenate([np.repeat(ids, len(ids)) for ids, _ in smooth])
                bj = np.concatenate([np.tile(ids, len(ids)) for ids, _ in smooth])
                bv = np.concatenate([block.reshape(-1) for _, block in smooth])
                K = K + sp.csr_matrix((bv, (bi, bj)), shape=K.shape)
            Csym, wsym = _held_symmetry_rows(system, weights, toggles, self.pinned_panels)
            # Which pairs these rows hold: put back when this factor is reused (see _factor).
            self.sym_cache = {k: system.cache.get(k) for k in ("unenforced_symmetry", "sym_problems")}
            self.C, self.wc, self.smooth = C, wc, smooth
            if Csym.shape[0]:
                self.Csym, self.wsym = Csym, wsym
        self.prox = prox
        K = K + sp.diags(prox)
        # Straight lines constrain each vertex across the line only, which couples u and
        # v: then u and v are solved together, one (2n, 2n) system instead of two.
        self.Cn, self.wn = None, None
        self.n = system.n_unknowns
        if stage == 2 and fits is not None and (Cn.shape[0] or self.Csym is not None):
            self.Cn, self.wn = Cn, wn
            K = sp.block_diag([K, K]) + Cn.T @ sp.diags(wn) @ Cn
            if self.Csym is not None:
                # Symmetry rows reflect (through an axis, or between pieces): they couple u and v too.
                K = K + self.Csym.T @ sp.diags(self.wsym) @ self.Csym
        K = K.tocsc()
        # Symmetric positive definite: a symmetric ordering and no pivoting halve the fill.
        self.lu = splu(K, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
        # Seam lengths couple u and v (a length is measured along a direction), which
        # the separable matrix above cannot hold: they are a low-rank update, solved
        # with the Woodbury identity (one extra solve per seam, once per factorisation).
        # Built on first use by the solve (see SEAM_LATE), not here.
        self.L_rows = None
        self.seam_cache = None  # which seams L_rows hold (see set_length_rows)
        self.seam_wanted = stage == 2 and fits is not None and toggles.seam and weights.sym > 0
        self.seconds = time.perf_counter() - t0

    def set_length_rows(self, system, weights, fits, toggles, Z, reuse: bool = False) -> None:
        """(Re)build the seam-length rows and their Woodbury factors; free segments'
        directions from layout ``Z`` (None: the stage-1 layout)."""
        rows, wl = _seam_length_rows(system, weights, fits, toggles, Z, self.pinned_panels, reuse)
        # Which seams these rows hold: put back into system.cache when this factor is
        # reused from the cache (see _factor), so the stretch guard and the result
        # read this solve's seams, not those of the last solve that built rows.
        self.seam_cache = {k: system.cache.get(k) for k in ("seam_problems", "free_seams", "held_seams")}
        if rows is not None and rows.shape[0] and self.Cn is not None:
            n = system.n_unknowns
            Ct = rows.T.toarray()  # (2n, r)
            sol = np.empty_like(Ct)
            for c0 in range(0, Ct.shape[1], 2):
                sol[:, c0 : c0 + 2] = self.lu.solve(np.ascontiguousarray(Ct[:, c0 : c0 + 2]))
            self.U2 = sol
            self.small_inv = np.linalg.inv(np.diag(1.0 / wl) + rows @ sol)
            self.L_rows, self.Cx, self.Cy, self.wl = rows.tocsr(), rows[:, :n], rows[:, n:], wl
        elif rows is not None and rows.shape[0]:
            n = system.n_unknowns
            Cx, Cy = rows[:, :n], rows[:, n:]
            rhs = np.hstack([Cx.T.toarray(), Cy.T.toarray()])  # (n, 2r)
            # Two columns at a time: SuperLU's many-column solve is far slower here.
            sol = np.empty_like(rhs)
            for c0 in range(0, rhs.shape[1], 2):
                sol[:, c0 : c0 + 2] = self.lu.solve(np.ascontiguousarray(rhs[:, c0 : c0 + 2]))
            r = rows.shape[0]
            self.U = np.stack([sol[:, :r], sol[:, r:]], axis=0)  # (2, n, r): K^-1 C^T per coordinate
            small = np.diag(1.0 / wl) + Cx @ self.U[0] + Cy @ self.U[1]
            self.small_inv = np.linalg.inv(small)
            self.L_rows, self.Cx, self.Cy, self.wl = rows, Cx, Cy, wl

    def length_target_rhs(self, system: System, Z: np.ndarray) -> np.ndarray | None:
        """(n, 2) right-hand side that makes the linearised seam rows exact at ``Z``.

        The rows measure a side's length along fixed tangents, which differs from
        the length of its polyline by up to a millimetre or two once the outline has
        moved; asking ``C z = C Z - (length_a - ease length_b)(Z)`` instead of
        ``C z = 0`` has the true lengths equal (times the ease) at the fixed point.
        """
        if self.L_rows is None:
            return None
        seams = system.cache.get("held_seams") or []
        if len(seams) != self.L_rows.shape[0]:
            return None
        mismatch = np.array(
            [
                np.linalg.norm(np.diff(Z[ca], axis=0), axis=1).sum()
                - ease * np.linalg.norm(np.diff(Z[cb], axis=0), axis=1).sum()
                for ca, cb, ease in seams
            ]
        )
        d = self.Cx @ Z[:, 0] + self.Cy @ Z[:, 1] - mismatch
        wd = self.wl * d
        return np.stack([self.Cx.T @ wd, self.Cy.T @ wd], axis=1)

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """(n, 2) solution of the full system, seam-length rows included."""
        if self.Cn is not None:
            z = self.lu.solve(np.ascontiguousarray(rhs.T.reshape(-1)))
            if self.L_rows is not None:
                z = z - self.U2 @ (self.small_inv @ (self.L_rows @ z))
            return z.reshape(2, -1).T
        z = self.lu.solve(rhs)
        if self.L_rows is None:
            return z
        c = self.Cx @ z[:, 0] + self.Cy @ z[:, 1]
        y = self.small_inv @ c
        return z - np.stack([self.U[0] @ y, self.U[1] @ y], axis=1)


# --------------------------------------------------------------- local step
def _jacobians(system: System, Z: np.ndarray) -> np.ndarray:
    """(m, 2, 2) J[f, c, d]: derivative of pattern coordinate c along rest axis d."""
    GU = system.G @ Z
    return GU.reshape(-1, 2, 2).transpose(0, 2, 1)


def _rest_stretch_D(system: System, Z: np.ndarray) -> np.ndarray:
    """(panels,) the stretch D (eq. 20) of every panel in layout ``Z`` against its rest
    triangles: the drape's, narrowed by the stretch prior (without one, the figure
    metrics.stretch_D gives against the drape)."""
    J = _jacobians(system, Z)
    det = np.abs(J[:, 0, 0] * J[:, 1, 1] - J[:, 0, 1] * J[:, 1, 0])
    safe = np.where(det > 1e-300, det, 1.0)
    # The columns of J^-1: the rest vectors of a unit pattern step along u and along v.
    ru = np.hypot(J[:, 1, 1], J[:, 1, 0]) / safe
    rv = np.hypot(J[:, 0, 1], J[:, 0, 0]) / safe
    d = np.where(det > 1e-300, np.sqrt((ru - 1) ** 2 + (rv - 1) ** 2), 1.0)  # a collapsed face: fully stretched
    n = len(system.panels)
    w = system.face_weight
    return np.bincount(system.face_panel, w * d, minlength=n) / np.maximum(
        np.bincount(system.face_panel, w, minlength=n), 1e-300
    )


def _closest_rotations(J: np.ndarray) -> np.ndarray:
    a, b, c, d = J[:, 0, 0], J[:, 0, 1], J[:, 1, 0], J[:, 1, 1]
    th = np.arctan2(c - b, a + d)
    co, si = np.cos(th), np.sin(th)
    return np.stack([np.stack([co, -si], -1), np.stack([si, co], -1)], -2)


def _inv2(M: np.ndarray):
    det = M[:, 0, 0] * M[:, 1, 1] - M[:, 0, 1] * M[:, 1, 0]
    safe = np.where(np.abs(det) > 1e-300, det, 1.0)
    inv = np.empty_like(M)
    inv[:, 0, 0] = M[:, 1, 1] / safe
    inv[:, 1, 1] = M[:, 0, 0] / safe
    inv[:, 0, 1] = -M[:, 0, 1] / safe
    inv[:, 1, 0] = -M[:, 1, 0] / safe
    return inv, det


def _stretch_targets(J: np.ndarray, R: np.ndarray) -> np.ndarray:
    """The Jacobian whose inverse has the columns of J^-1 normalised (unit 3D warp and weft steps)."""
    K, det = _inv2(J)
    norms = np.linalg.norm(K, axis=1)  # (m, 2): 3D lengths of the pattern's unit u and v steps
    ok = (det > 1e-12) & np.all(norms > 1e-12, axis=1)
    Kn = K / np.where(ok[:, None], norms, 1.0)[:, None, :]
    T, detn = _inv2(Kn)
    ok &= detn > 0.05  # nearly parallel warp and weft: fall back to the rotation
    T[~ok] = R[~ok]
    return T


def _reflect_fit(X1: np.ndarray, X2: np.ndarray):
    """Axis (point c, unit normal n) that best reflects X2 onto X1."""
    d = X1 - X2
    M = d.T @ d
    if np.trace(M) < 1e-18:
        # Already symmetric: take the axis perpendicular to the pair spread.
        n = np.array([1.0, 0.0])
    else:
        w, v = np.linalg.eigh(M)
        n = v[:, -1]
    c = 0.5 * (X1 + X2).mean(axis=0)
    return c, n


def _procrustes(A: np.ndarray, B: np.ndarray, reflect: bool):
    """Orthogonal Q (det -1 if ``reflect`` else +1) and centroids with A - ca ~ (B - cb) Q^T."""
    ca, cb = A.mean(axis=0), B.mean(axis=0)
    H = (B - cb).T @ (A - ca)
    U, _s, Vt = np.linalg.svd(H)
    sign = -1.0 if reflect else 1.0
    Dm = np.diag([1.0, sign * np.sign(np.linalg.det(Vt.T @ U.T)) or 1.0])
    Q = Vt.T @ Dm @ U.T
    return Q, ca, cb


# ------------------------------------------------------------------- solve
def _template_turn(p: PanelData, Z: np.ndarray) -> float | None:
    """The turn (radians, counter-clockwise) that points the panel's segments the template's way.

    Every segment matched to a template segment with a direction votes with the
    angle from its chord (first corner to last) to the template's chord, weighted
    by its length; the turn is the weighted median on the circle (the angle with
    the least length-weighted absolute disagreement).  The median, not the mean:
    a template is another design of the garment type, whose slanted side seams or
    collar points differ from this one's while its hems and centre lines agree
    (corpus, built-in templates chosen automatically, turning the finished
    layouts: pieces more than 5 degrees off their true grain 28/235 with the
    median, 44/235 with the mean, 74/235 along the up axis; 30/235 when the solve
    turns them, after stage 1 too, so the stretch term measures along this warp).
    Where the panel has a centre line (straight segments sewn to its mirror
    image: a bodice half's centre front or back) of at least CENTRE_LINE_SHARE
    of the outline, only the centre line votes: a pattern maker sets the grain
    parallel to it, and a bodice's hem, shoulders and sides slope differently
    from design to design (26 -> 20/235 pieces more than 5 degrees off, see
    CENTRE_LINE_SHARE).  None when less than half the outline has template
    directions.
    """
    angles, weights, total = [], [], 0.0
    # The centre line: straight segments sewn to the panel's mirror image.
    other = mirror_label(p.name)
    centre = [
        s
        for s in p.segments
        if s.kind == "straight" and s.direction is not None and s.partner is not None and s.partner[0] == other
    ]
    perimeter = sum(s.length for s in p.segments)
    segs = centre if centre and sum(s.length for s in centre) >= CENTRE_LINE_SHARE * perimeter else p.segments
    for s in segs:
        total += s.length
        if s.direction is None:
            continue
        c = Z[p.offset + s.verts[-1]] - Z[p.offset + s.verts[0]]
        length = float(np.hypot(*c))
        if not length > 0:
            continue
        d = s.direction
        angles.append(np.arctan2(c[0] * d[1] - c[1] * d[0], c[0] * d[0] + c[1] * d[1]))
        weights.append(s.length)
    if not angles or sum(weights) < 0.5 * total:
        return None
    th, w = np.asarray(angles), np.asarray(weights)
    gap = np.abs(np.angle(np.exp(1j * (th[:, None] - th[None, :]))))  # (candidate, vote)
    return float(th[int(np.argmin(gap @ w))])


def _orient(system: System, Z: np.ndarray) -> np.ndarray:
    """Rotate every panel so its grain points along +v.

    The grain is the template's (its panel's +y, found from the segments'
    directions, see :func:`_template_turn`) where the match carries directions,
    pointing up rather than down; else the panel's 3D grain, by default the
    garment's up axis.  A skirt piece the template turns more than PLUMB_LIMIT
    off that grain follows the grain instead.
    """
    Z = Z.copy()
    J = _jacobians(system, Z)
    g2 = np.einsum("mcd,md->mc", J, system.rest_up)  # up axis in pattern space per face
    for i, p in enumerate(system.panels):
        sel = system.face_panel == i
        w = system.area3[sel]
        v = (g2[sel] * w[:, None]).sum(axis=0)
        has_up = np.linalg.norm(v) >= 1e-9 * max(w.sum(), 1e-300)
        up_turn = float(np.arctan2(v[0], v[1])) if has_up else 0.0  # rotates v onto +y
        ang = _template_turn(p, Z)
        if ang is None:
            if not has_up:
                continue
            ang = up_turn
        elif has_up:
            off = abs(np.angle(np.exp(1j * (ang - up_turn))))
            if off > np.pi / 2:
                # The template gives the grain's line; the up axis which way is up.
                ang, off = ang + np.pi, np.pi - off
            if off > PLUMB_LIMIT and p.name.startswith(PLUMB_PIECES):
                ang = up_turn
        co, si = np.cos(ang), np.sin(ang)
        Rm = np.array([[co, -si], [si, co]])
        block = slice(p.offset, p.offset + p.n)
        centre = Z[block].mean(axis=0)
        Z[block] = (Z[block] - centre) @ Rm.T + centre
        for s in p.segments:
            if s.kind == "curve" and s.cp_offset >= 0:
                cp = slice(s.cp_offset, s.cp_offset + s.n_control - 2)
                Z[cp] = (Z[cp] - centre) @ Rm.T + centre
    return Z


def initial_layout(system: System) -> np.ndarray:
    """(n_unknowns, 2) the LSCM start of every panel, upright, panels side by side."""
    Z = np.zeros((system.n_unknowns, 2))
    for p in system.panels:
        Z[p.offset : p.offset + p.n] = _lscm_init(p.V3, p.faces, p.outer)
    return _orient(system, Z)


def _flipped_count(system: System, Z: np.ndarray, i: int) -> int:
    p = system.panels[i]
    Q = Z[p.offset + p.faces]
    s = (Q[:, 1, 0] - Q[:, 0, 0]) * (Q[:, 2, 1] - Q[:, 0, 1]) - (Q[:, 1, 1] - Q[:, 0, 1]) * (Q[:, 2, 0] - Q[:, 0, 0])
    return int(np.sum(~(s > 0)))


def _panel_rigid_energies(system: System, Z: np.ndarray) -> np.ndarray:
    """(panels,) every panel's ARAP energy (area-weighted distance of its faces from rotations)."""
    J = _jacobians(system, Z)
    err = system.face_weight * np.sum((J - _closest_rotations(J)) ** 2, axis=(1, 2))
    return np.bincount(system.face_panel.astype(np.int64), weights=err, minlength=len(system.panels))


def _restart_stage1(system: System, Z: np.ndarray, fac1, weights: Weights, failed: set, iterations: int):
    """Stage 1 again from the rotation-field start; per panel the better of the two results.

    LSCM's scale drifts along long curved panels, and from a badly bent start the
    local/global iterations stop in a local minimum: skirt_1004_001's circle-skirt
    front kept a kink with 8 inverted triangles, 262 mm rms off its true pattern,
    and skirt_2003_002's skirt panels an "S" 170 mm off.  The rotation-field start
    (:mod:`garment_studio.flatten.rotation_field`) keeps every face's size and
    spreads the drape's curvature over the rotations: 92, 42 and 47 mm, no flips.
    It is not better everywhere: on long thin strips (waistbands, flounces) it
    bends the strip along the drape's curvature, away from their straight true
    patterns, at an ARAP energy no lower than LSCM's.  So a panel takes the
    restarted result where it has fewer inverted faces, or as many and at most
    RESTART_ENERGY_SHARE of the ARAP energy (measured on the corpus: every panel
    that switched came closer to its true pattern, mean rms 9.8 -> 8.4 mm; taking
    the restart at any lower energy instead: 94.5 % -> 91.5 % of panels within
    1.1x libigl ARAP's truth rms).  Costs one rotation field per panel and
    ``iterations`` more stage-1 steps.
    """
    from garment_studio.flatten.rotation_field import rotation_field_layout

    Zr = Z.copy()
    restarted = []
    for i, p in enumerate(system.panels):
        block = slice(p.offset, p.offset + p.n)
        try:
            uv = rotation_field_layout(p.V3, p.faces)
        except (RuntimeError, ValueError, np.linalg.LinAlgError):
            uv = None
        if uv is None:
            continue
        # Rigidly onto the current layout, so the gauge (and any user pin) stays near.
        Q, ca, cb = _procrustes(Z[block], uv, reflect=False)
        Zr[block] = ca + (uv - cb) @ Q.T
        restarted.append(i)
    if not restarted:
        return Z
    # Stage 1's matrix is block diagonal per panel: the restarted panels iterate
    # independently of the others.
    for _ in range(iterations):
        _, _, _, rhs = _iterate(system, Zr, fac1, weights, 1)
        Zr = _finite_or_previous(system, fac1.solve(rhs), Zr, failed)
    out = Z.copy()
    energy_r, energy = _panel_rigid_energies(system, Zr), _panel_rigid_energies(system, Z)
    for i in restarted:
        p = system.panels[i]
        flips_r, flips = _flipped_count(system, Zr, i), _flipped_count(system, Z, i)
        if flips_r < flips or (flips_r == flips and energy_r[i] < RESTART_ENERGY_SHARE * energy[i]):
            out[p.offset : p.offset + p.n] = Zr[p.offset : p.offset + p.n]
    return out


def _outline_mask(p: PanelData) -> np.ndarray:
    """(n,) bool: the panel's outline and hole vertices."""
    mask = np.zeros(p.n, dtype=bool)
    mask[p.outer] = True
    for hole in p.holes:
        mask[hole] = True
    return mask


def _repair_flips(
    system: System, Z: np.ndarray, toggles: Toggles | None = None, pin_ids: np.ndarray | None = None
) -> np.ndarray:
    """Every panel's inverted or collapsed faces repaired locally, the outline held (see
    :mod:`garment_studio.flatten.untangle`); what could not be repaired goes to the problems.

    The last line of defence after stage 2 and after a warm re-solve: the
    least-squares energy has no barrier against inversion, so a constraint or a
    weight change can still fold a few triangles.  The outline holds but for
    the open edges the solve left free (a hem the drape folds, where the flips
    tend to be), whose vertices other than the corners may move with the repair.
    Pinned vertices (``pin_ids``, unknown indices) never move.
    """
    from garment_studio.flatten.untangle import repair_flips

    fits = system.cache.get("solved_fits", {})
    notes = []
    repaired = 0
    for i, p in enumerate(system.panels):
        if not _flipped_count(system, Z, i):
            continue
        fixed = _outline_mask(p)
        block = slice(p.offset, p.offset + p.n)
        # The whole outline held first; only if flips remain, the free open edges too.
        free_hems = fixed.copy()
        for s in p.segments:
            fit = fits.get((p.name, s.name))
            if s.open_edge and not (_kind_on(s.kind, toggles) and fit is not None and "skip" not in fit):
                free_hems[s.verts[1:-1]] = False
        if pin_ids is not None:
            pins = np.asarray(pin_ids, dtype=np.int64) - p.offset
            pins = pins[(pins >= 0) & (pins < p.n)]
            fixed[pins] = free_hems[pins] = True
        for keep in (fixed,) if np.array_equal(fixed, free_hems) else (fixed, free_hems):
            if not _flipped_count(system, Z, i):
                break
            uv, report = repair_flips(Z[block], p.faces, p.V3, keep)
            if np.all(np.isfinite(uv)) and report.bad_after < report.bad_before:
                Z = Z.copy()
                Z[block] = uv
                repaired += report.bad_before - report.bad_after
        left = _flipped_count(system, Z, i)
        if left:
            notes.append(f"panel {p.name!r}: {left} inverted triangle(s) could not be repaired")
    system.cache["flip_problems"] = notes
    system.cache["flips_repaired"] = repaired
    return Z


def _open_rings(system: System, Z: np.ndarray, skip=frozenset()) -> tuple[np.ndarray, list[str]]:
    """``Z`` with every panel whose outline overlaps itself by winding past a full turn
    opened (see :func:`garment_studio.flatten.untangle.open_ring`), and a note for each;
    the panels in ``skip`` (pinned by the user, whose pins fix them) stay as they are.

    A piece that overlaps itself cannot be cut; a circular flounce or tier does so
    when the drape hides length it has (see _outline_problems).  The opened piece is
    shortened round the ring, which its stretch D shows; its curves' control points
    are refitted to the moved outline so they stay on their splines.
    """
    from garment_studio.flatten.metrics import outline_self_intersects
    from garment_studio.flatten.untangle import open_ring

    notes = []
    for i, p in enumerate(system.panels):
        X = Z[p.offset + p.outer]
        if i in skip or len(X) < 3 or not np.all(np.isfinite(X)) or not outline_self_intersects(X):
            continue
        block = slice(p.offset, p.offset + p.n)
        opened = open_ring(Z[block], p.faces, p.outer)
        if opened is None or outline_self_intersects(opened[0][p.outer]):
            continue
        uv, span, target = opened
        flips = _flipped_count(system, Z, i)
        trial = Z.copy()
        trial[block] = uv
        if _flipped_count(system, trial, i) > flips:
            continue
        Z = _refit_curves(system, trial, i)
        notes.append(
            f"panel {p.name!r}: its flattened outline wound {np.degrees(span):.0f} degrees round and overlapped "
            f"itself; it was opened to {np.degrees(target):.0f} degrees, {100 * (1 - target / span):.0f} % shorter "
            "round the ring (a gathered edge that the sewn 3D mesh shows shorter than it is cut does this: "
            "check the gathers against the template)"
        )
    return Z, notes


def _refit_curves(system: System, Z: np.ndarray, i: int) -> np.ndarray:
    """``Z``, changed in place, with panel ``i``'s curve control points refitted to its
    outline as it now lies (after a repair moved outline points), so they stay on
    their splines."""
    p = system.panels[i]
    fits = system.cache.get("solved_fits", {})
    uv = Z[p.offset : p.offset + p.n]
    for s in p.segments:
        fit = fits.get((p.name, s.name), {})
        if s.kind == "curve" and "knots" in fit and s.n_control > 2:
            P = bspline.fit_clamped(uv[s.verts], fit["t"], fit["knots"])
            Z[s.cp_offset : s.cp_offset + s.n_control - 2] = P[1:-1]
    return Z


def _unfold_outlines(system: System, Z: np.ndarray, skip=frozenset()) -> tuple[np.ndarray, list[str]]:
    """``Z`` with every panel's local outline folds straightened (see
    :func:`garment_studio.flatten.untangle.local_folds`), and a note for each panel.

    Where a boundary zig-zags through the triangles (a remeshed or scanned garment's
    segmentation), a few outline points can fold over their neighbours without any
    triangle inverting; such a piece cannot be cut.  The points of every fold that
    takes at most untangle.LOCAL_FOLD_EDGES outline edges off the outline go onto
    the chord across it, the faces beside them are repaired if that inverts any
    (the outline held), and the change is kept only if the outline no longer
    crosses itself and no more faces are inverted than before (so one fold too long
    to straighten keeps the piece's shorter ones too: it cannot be cut either way).
    Panels in ``skip`` (pinned) stay as they are.
    """
    from garment_studio.flatten.metrics import outline_self_intersects, polyline_length, signed_areas
    from garment_studio.flatten.untangle import LOCAL_FOLD_EDGES, local_folds, repair_flips, straighten_folds

    notes = []
    for i, p in enumerate(system.panels):
        X = Z[p.offset + p.outer]
        if i in skip or len(X) < 6 or not np.all(np.isfinite(X)) or not outline_self_intersects(X):
            continue
        b = len(X)
        edge = float(np.median(np.linalg.norm(X - np.roll(X, -1, axis=0), axis=1)))
        folds = []
        for f, g in local_folds(X):
            run = X[np.arange(f, g + 2) % b]
            if polyline_length(run) - np.linalg.norm(run[-1] - run[0]) <= LOCAL_FOLD_EDGES * edge:
                folds.append((f, g))
        if not folds:
            continue
        block = slice(p.offset, p.offset + p.n)
        uv = straighten_folds(Z[block], p.outer, folds)
        # The repair below holds the outline, so it cannot uncross it: test first.
        if outline_self_intersects(uv[p.outer]):
            continue
        uv, _ = repair_flips(uv, p.faces, p.V3, _outline_mask(p))
        trial = Z.copy()
        trial[block] = uv
        if not np.all(np.isfinite(uv)) or _flipped_count(system, trial, i) > _flipped_count(system, Z, i):
            continue
        moved = np.linalg.norm(uv - Z[block], axis=1)
        interior = ~_outline_mask(p)
        shorter = polyline_length(np.vstack([X, X[:1]])) - polyline_length(np.vstack([uv[p.outer], uv[p.outer][:1]]))
        area3 = 0.5 * np.linalg.norm(
            np.cross(p.V3[p.faces[:, 1]] - p.V3[p.faces[:, 0]], p.V3[p.faces[:, 2]] - p.V3[p.faces[:, 0]]), axis=1
        )
        squeezed = int(
            np.sum((signed_areas(uv, p.faces) < 0.5 * area3) & np.isin(p.faces, np.flatnonzero(moved > 0)).any(1))
        )
        Z = _refit_curves(system, trial, i)
        notes.append(
            f"panel {p.name!r}: its flattened outline folded over itself at {len(folds)} place(s) (a boundary "
            f"zig-zagging through the triangles); straightened there: outline points moved up to "
            f"{moved[p.outer].max():.1f} mm, the outline {shorter:.0f} mm shorter"
            + (
                f", inner points moved up to {inner:.1f} mm"
                if (inner := moved[interior].max(initial=0.0)) > 0.05
                else ""
            )
            + (f", {squeezed} face(s) squeezed to under half their area" if squeezed else "")
        )
    return Z, notes


def _outline_problems(system: System, Z: np.ndarray) -> list[str]:
    """A note for every panel whose flattened outline crosses itself (it cannot be cut as it is).

    Seen on the corpus's circle-skirt tier (skirt_1004_001 skirt_front_0): its
    waist is gathered onto a 23 % shorter edge, the sewn 3D mesh shows the short
    length (882 mm against 1142 mm cut), and a ring that short inside closes
    past a full turn (406 degrees where the true pattern has 337).  The flattening
    cannot see the gathers; _open_rings opens such a ring, so what is left here
    crosses itself some other way.
    """
    from garment_studio.flatten.metrics import outline_self_intersects

    notes = []
    for p in system.panels:
        X = Z[p.offset + p.outer]
        if len(X) >= 3 and np.all(np.isfinite(X)) and outline_self_intersects(X):
            notes.append(
                f"panel {p.name!r}: its flattened outline overlaps itself, so it cannot be cut as it is "
                "(a segmentation boundary that zig-zags, or a piece the drape folds onto itself)"
            )
    return notes


def _energies(system, Z, J, R, T_s, weights, toggles, fac: _Factor | None) -> dict:
    fw = system.face_weight
    n_p = max(len(system.panels), 1)
    e = {
        "stretch": float(np.sum(fw * np.sum((J - T_s) ** 2, axis=(1, 2)))) / n_p,
        "rigid": float(np.sum(fw * np.sum((J - R) ** 2, axis=(1, 2)))) / n_p,
        "boundary": 0.0,
        "sym": 0.0,
    }
    if fac is not None and fac.C is not None:
        if fac.C.shape[0]:
            res = fac.C @ Z
            e["boundary"] = float(np.sum(fac.wc * np.sum(res**2, axis=1))) / max(weights.boundary, 1e-300) / n_p
        if fac.Cn is not None:
            res = fac.Cn @ Z.T.reshape(-1)
            e["boundary"] += float(np.sum(fac.wn * res**2)) / max(weights.boundary, 1e-300) / n_p
        for ids, block in fac.smooth:
            P = Z[ids]
            e["boundary"] += float(np.trace(P.T @ block @ P)) / max(weights.boundary, 1e-300) / n_p
        if fac.Csym is not None:
            res = fac.Csym @ Z.T.reshape(-1)
            e["sym"] += float(np.sum(fac.wsym * res**2)) / max(weights.sym, 1e-300) / n_p
        if fac.L_rows is not None:
            res = fac.Cx @ Z[:, 0] + fac.Cy @ Z[:, 1]
            e["sym"] += float(np.sum(fac.wl * res**2)) / max(weights.sym, 1e-300) / n_p
    e["total"] = (
        _ws(weights) * e["stretch"]
        + weights.rigid * e["rigid"]
        + weights.boundary * e["boundary"]
        + weights.sym * e["sym"]
    )
    return e


def _factor(system: System, weights: Weights, toggles: Toggles, fits, stage: int, fits_key, pinned=()) -> _Factor:
    # Pinned vertices change the matrix; their targets only the right-hand side.
    key = (
        stage,
        tuple(weights.as_dict().values()),
        tuple(toggles.as_dict().values()) if stage == 2 else (),
        fits_key,
        tuple(int(i) for i in pinned),
    )
    cache = system.cache.setdefault("factors", {})
    if key not in cache:
        if len(cache) > 8:
            cache.clear()
        cache[key] = _Factor(system, weights, toggles, fits, stage, pinned)
    else:
        for kept in (cache[key].seam_cache, cache[key].sym_cache):
            system.cache.update({k: v for k, v in (kept or {}).items() if v is not None})
    return cache[key]


def _iterate(system: System, Z: np.ndarray, fac: _Factor, weights: Weights, stage: int):
    """One local/global step: returns the new unknowns and the energies of the old ones."""
    J = _jacobians(system, Z)
    R = _closest_rotations(J)
    T_s = _stretch_targets(J, R) if weights.stretch > 0 else R
    T = (_ws(weights) * T_s + weights.rigid * R) / (_ws(weights) + weights.rigid)
    Tflat = T.transpose(0, 2, 1).reshape(-1, 2)  # rows (f, d), columns c, as G
    rhs = (_ws(weights) + weights.rigid) * (system.G.T @ (np.repeat(system.face_weight, 2)[:, None] * Tflat))
    rhs += fac.prox[:, None] * Z
    return J, R, T_s, rhs


def _finite_or_previous(system: System, Znew: np.ndarray, Zold: np.ndarray, failed: set) -> np.ndarray:
    """Keep the previous layout of any panel whose solve produced NaN/inf (never NaN out)."""
    if np.all(np.isfinite(Znew)):
        return Znew
    Z = Znew.copy()
    for i, p in enumerate(system.panels):
        block = slice(p.offset, p.offset + p.n)
        if not np.all(np.isfinite(Z[block])):
            Z[block] = Zold[block]
            failed.add(i)
    bad = ~np.all(np.isfinite(Z), axis=1)
    Z[bad] = Zold[bad]
    return Z


def solve(
    system: System,
    weights: Weights | None = None,
    toggles: Toggles | None = None,
    start=None,
    stage1_iterations: int = STAGE1_ITERATIONS,
    stage2_iterations: int | None = None,
    pins: dict | None = None,
):
    """Flatten every panel; a generator of :class:`SolveStep`, one per iteration.

    Parameters
    ----------
    system : System
        From :func:`prepare`.
    weights, toggles : Weights, Toggles
        Defaults: the paper's weights, every constraint on.
    start : SolveStep or (n_unknowns, 2) array, optional
        A previous result: warm start (stage 1 and the LSCM start are skipped,
        the lines and splines are refitted from ``start``).
    stage1_iterations, stage2_iterations : int
        Defaults 5 and 15 (10 on a warm start).
    pins : dict, optional
        ``{vertex unknown: (u, v)}`` mm: vertices held at a place (a corner dragged
        in the editor), by a stiff proximal term in stage 2 (see PIN_STIFFNESS).
        A pinned panel has no other gauge, is moved rigidly onto its pins on a
        cold start and is not turned upright at the end.

    Yields
    ------
    SolveStep
        Every iteration; the last one has ``final=True``.  Stop iterating to cancel.
    """
    weights = weights or Weights()
    toggles = toggles or Toggles()
    t0 = time.perf_counter()
    # The seams and symmetry pairs a solve holds are written where their rows are built
    # (or put back with a cached factorisation): a solve without them holds none.
    system.cache.update(free_seams=set(), held_seams=[], seam_problems=[], unenforced_symmetry=set(), sym_problems=[])
    failed: set[int] = set()
    any_constraint = any(toggles.as_dict().values())
    pin_ids, pin_targets = _check_pins(system, pins)
    if start is None:
        Z = initial_layout(system)
        fac1 = _factor(system, weights, toggles, None, 1, None)
        for it in range(stage1_iterations):
            J, R, T_s, rhs = _iterate(system, Z, fac1, weights, 1)
            Znew = _finite_or_previous(system, fac1.solve(rhs), Z, failed)
            e = _energies(system, Z, J, R, T_s, weights, toggles, None)
            Z = Znew
            yield SolveStep(1, it, Z[: system.n_vertices], Z[system.n_vertices :], e, time.perf_counter() - t0)
        Z = _restart_stage1(system, Z, fac1, weights, failed, stage1_iterations)
        Z = _orient(system, Z)
        if len(pin_ids):
            Z = _align_pinned(system, Z, pin_ids, pin_targets)
        n2 = STAGE2_ITERATIONS if stage2_iterations is None else stage2_iterations
    else:
        Z0 = start if isinstance(start, np.ndarray) else np.concatenate([start.uv, start.control])
        Z = np.array(Z0, dtype=np.float64, copy=True)
        if Z.shape != (system.n_unknowns, 2):
            raise ValueError(f"The parameter `start` must have shape ({system.n_unknowns}, 2), got {Z.shape}")
        n2 = WARM_ITERATIONS if stage2_iterations is None else stage2_iterations
    reuse = start is not None and "fits" in system.cache and system.cache.get("fits_size") == system.n_unknowns
    if reuse:
        # Warm start: the lines, splines and axes fitted after the first solve's stage 1
        # still describe the pattern, and keeping them keeps the factorisations cached
        # per weight setting valid (a weight change refactors once, nothing else).
        # Toggles.bent only changes which bent lines are held, decided on the bends
        # the first solve's stage 1 measured.
        fits = _hold_bent(system.cache["fits"], toggles.bent)
    else:
        fits = _fit_segments(system, Z, toggles.bent)
        # Start the control points on their fitted splines.
        for p in system.panels:
            for s in p.segments:
                if s.kind == "curve":
                    Z[s.cp_offset : s.cp_offset + s.n_control - 2] = fits[(p.name, s.name)]["P"][1:-1]
        system.cache["fits"] = fits
        system.cache["fits_size"] = system.n_unknowns
        system.cache["fit_layout"] = Z.copy()
        system.cache["fits_id"] = system.cache.get("fits_id", 0) + 1
    fits_key = system.cache["fits_id"]
    if len(pin_ids):
        fits, pinned_lines = _hold_pinned_lines(system, fits, Z, pin_ids, pin_targets)
        if pinned_lines:
            fits_key = (fits_key, pinned_lines)
    # What this solve holds (a pinned solve holds more lines than the stage-1 fits say).
    system.cache["solved_fits"] = fits
    system.cache["fit_problems"] = [f["skip"] for f in fits.values() if "skip" in f]
    fac2 = (
        _factor(system, weights, toggles, fits, 2, fits_key, pin_ids)
        if any_constraint
        else _factor(system, weights, toggles, None, 1, None, pin_ids)
    )
    e = None
    seam_rows = fac2.seam_wanted
    if seam_rows and fac2.L_rows is None and not (start is None and SEAM_LATE):
        # A warm start holds the seams the solve that made its start held.
        fac2.set_length_rows(system, weights, fits, toggles, Z, reuse=start is not None)
    # Cold solves only: a warm one starts from lines already straight.  A pinned solve
    # holds its lines between the pins (see _hold_pinned_lines).
    cold = start is None and not len(pin_ids) and toggles.straight and any_constraint
    refit_at = {int(f * n2) for f in LINE_REFITS} if cold else set()
    # What the held bent lines cost is judged against the stage-1 stretch (see
    # BENT_STRETCH_LIMIT), kept for warm re-solves (turning Toggles.bent on is one).
    if start is None:
        system.cache["stage1_layout"] = Z.copy()
    guarded = toggles.straight or toggles.curve  # lines and curves held for want of jitter are guarded too
    stage1 = system.cache.get("stage1_layout") if guarded and any_constraint and not len(pin_ids) else None

    def refactor(new_fits):
        nonlocal fits, fac2
        fits = new_fits
        system.cache["fits"] = system.cache["solved_fits"] = fits
        system.cache["fits_id"] += 1
        system.cache["fit_problems"] = [f["skip"] for f in fits.values() if "skip" in f]
        fac2 = _factor(system, weights, toggles, fits, 2, system.cache["fits_id"], pin_ids)
        if seam_rows and fac2.L_rows is None:
            fac2.set_length_rows(system, weights, fits, toggles, Z, reuse=True)

    def step(Z):
        J, R, T_s, rhs = _iterate(system, Z, fac2, weights, 2)
        # Seam rows are linear along fixed tangents: retarget them so the sides'
        # polyline lengths (what a pattern maker measures) agree at convergence.
        extra = fac2.length_target_rhs(system, Z)
        if extra is not None:
            rhs = rhs + extra
        if len(pin_ids):
            # The proximal term holds pins where they are (prox * Z); pull them to their targets.
            rhs[pin_ids] += fac2.user_pin_w[:, None] * (pin_targets - Z[pin_ids])
        Znew = _finite_or_previous(system, fac2.solve(rhs), Z, failed)
        return Znew, _energies(system, Z, J, R, T_s, weights, toggles, fac2)

    for it in range(n2):
        if it == (n2 // 3 if SEAM_LATE else n2 // 2) and seam_rows and start is None:
            # Free (unconstrained) seam sides move in stage 2: measure their lengths
            # along where they are now (one refresh of the low-rank update).
            fac2.set_length_rows(system, weights, fits, toggles, Z)
        # The lines' directions where stage 2 has turned them (see _refit_lines):
        # one more factorisation; warm re-solves keep these fits.
        refit = _refit_lines(system, fits, Z) if it in refit_at else None
        if refit is not None:
            refactor(refit)
        Z, e = step(Z)
        if it < n2 - 1:
            yield SolveStep(2, it, Z[: system.n_vertices], Z[system.n_vertices :], e, time.perf_counter() - t0)
    # At most three rounds: the lines bent past STRAIGHT_LIMIT go first (see _release_costly_bent).
    for _ in range(3 if stage1 is not None else 0):
        released = _release_costly_bent(
            system, fits, stage1, Z, _held_seam_neighbours(system) if seam_rows else {}, toggles
        )
        if released is None:
            break
        yield SolveStep(2, n2 - 1, Z[: system.n_vertices], Z[system.n_vertices :], e, time.perf_counter() - t0)
        new_fits, restart = released
        Z = Z.copy()  # the steps handed out hold views of Z
        for i in restart:  # see BENT_RESTART_LIMIT
            block = _panel_unknowns(system.panels[i])
            Z[block] = stage1[block]
        refactor(new_fits)
        for it in range(WARM_ITERATIONS):
            Z, e = step(Z)
            if it < WARM_ITERATIONS - 1:
                yield SolveStep(2, n2 + it, Z[: system.n_vertices], Z[system.n_vertices :], e, time.perf_counter() - t0)
        n2 += WARM_ITERATIONS
    Z = _repair_flips(system, Z, toggles, pin_ids)
    pinned = set(_pinned_panels(system, pin_ids).tolist())
    Z, opened = _open_rings(system, Z, skip=pinned)
    Z, unfolded = _unfold_outlines(system, Z, skip=pinned)
    system.cache["outline_problems"] = opened + unfolded + _outline_problems(system, Z)
    J = _jacobians(system, Z)
    R = _closest_rotations(J)
    e = _energies(system, Z, J, R, _stretch_targets(J, R), weights, toggles, fac2)
    upright = _orient(system, Z)
    for i in np.unique(_pinned_panels(system, pin_ids)):
        # Its pins fix where a pinned panel lies: turning it would take them off their targets.
        block = _panel_unknowns(system.panels[i])
        upright[block] = Z[block]
    Z = upright
    e["failed_panels"] = [system.panels[i].name for i in sorted(failed)]
    system.cache.pop("factors_last", None)
    decisions = {k: v for k in DECISIONS if (v := system.cache.get(k)) is not None}
    yield SolveStep(
        2, n2 - 1, Z[: system.n_vertices], Z[system.n_vertices :], e, time.perf_counter() - t0, True, decisions
    )


def run(system: System, weights=None, toggles=None, start=None, **kwargs) -> SolveStep:
    """Exhaust :func:`solve` and return its final step."""
    step = None
    for step in solve(system, weights, toggles, start, **kwargs):  # noqa: B007 - keep the last
        pass
    return step


def panel_uv(system: System, step: SolveStep, index: int) -> np.ndarray:
    """(k, 2) mm layout of panel ``index`` (its local vertex order)."""
    p = system.panels[index]
    return step.uv[p.offset : p.offset + p.n]

"""Pattern pieces as a cutting room wants them: sew line, seam allowance, notches, grain, labels.

A :class:`Piece` is a closed sew line made of :class:`Segment` runs between
corners (counter-clockwise, the piece's surface on the left), in millimetres.
Everything an exporter draws is derived from it by plain functions:
:func:`sew_line`, :func:`cut_line` (the sew line pushed out by each segment's
seam allowance, corners mitred where the offset lines meet), :func:`place_notches`
(matching notches on both sides of every seam), :func:`pair_mirrored`
(left/right pieces as one "cut 1 pair"), :func:`join_on_fold` (two halves as one
piece cut on the fold).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from garment_studio.export.curves import point_at_fraction, polyline_length

#: Millimetres per output unit.
UNITS = {"mm": 1.0, "cm": 10.0, "inch": 25.4}
#: Notch shapes: slit and V (ASTM layer 4), T (80), castle (81), check (82), U (83).
NOTCH_KINDS = ("slit", "V", "T", "castle", "check", "U")

DEFAULT_SEAM_ALLOWANCE = 10.0  # mm, on sewn edges
DEFAULT_HEM_ALLOWANCE = 30.0  # mm, on open edges (hems, necklines, cuffs)
# Segments at most this long, in allowances and in mm (a step or a notch in an outline
# where a segmentation zig-zags), get round-joined allowance strips and are bridged
# by the cut line instead of refused when their allowance folds (see cut_polygon).
SHORT_SEGMENT_ALLOWANCES = 3.0
SHORT_SEGMENT_MM = 30.0


def _is_short(length: float, allowance: float) -> bool:
    return length <= min(SHORT_SEGMENT_ALLOWANCES * allowance, SHORT_SEGMENT_MM)


class ExportError(ValueError):
    """A pattern that cannot be exported as asked (the message says why, in one line)."""


@dataclass(frozen=True)
class Segment:
    """One run of a piece's sew line between two corners.

    Attributes
    ----------
    name : str
        Unique within the piece.
    points : (k, 2) float64
        Sew-line polyline in mm, both corners included, in loop order.
    kind : {"straight", "curve"}
    beziers : (m, 4, 2) float64 or None
        Exact cubic Bezier pieces of a curve when known (from a specification);
        None for a straight segment or a curve known only as a polyline.
    arc : (radius, large_arc, right) or None
        GarmentCode's circle parameters (radius in mm) when the segment is a circle arc.
    allowance : float or None
        Seam allowance in mm; None takes the global seam or hem allowance.
    open_edge : bool
        An unsewn edge (hem, neckline, cuff): gets the hem allowance.
    fold : bool
        The piece is cut on the fold along this (straight) segment: allowance 0.
    partner : (piece, segment) or None
        The segment sewn to this one.
    partner_reversed : bool
        The partner runs the other way along the seam.
    label : str
        A name from the source (GarmentCode's edge label, a template's segment name).
    dart : bool
        A leg of a dart (sewn to another segment of the same piece).
    """

    name: str
    points: np.ndarray
    kind: str = "straight"
    beziers: np.ndarray | None = None
    arc: tuple[float, bool, bool] | None = None
    allowance: float | None = None
    open_edge: bool = False
    fold: bool = False
    partner: tuple[str, str] | None = None
    partner_reversed: bool = True
    label: str = ""
    dart: bool = False

    def __post_init__(self):
        pts = np.array(self.points, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 2:
            raise ExportError(f"segment {self.name!r}: `points` must be a (k >= 2, 2) array, got shape {pts.shape}")
        if not np.isfinite(pts).all():
            raise ExportError(f"segment {self.name!r}: `points` holds NaN or infinite coordinates")
        pts.setflags(write=False)
        object.__setattr__(self, "points", pts)

    @property
    def length(self) -> float:
        return polyline_length(self.points)

    @property
    def sewn(self) -> bool:
        return self.partner is not None and not self.fold


@dataclass(frozen=True)
class Notch:
    """A notch on the sew line of one segment.

    ``position`` is on the sew line; ``inward`` the unit direction into the piece
    (the notch is cut from the cut line towards the sew line, ``depth`` long).
    ``fraction`` is the arc-length fraction along the segment, in its own direction.
    """

    segment: str
    fraction: float
    position: np.ndarray
    inward: np.ndarray
    kind: str = "slit"
    depth: float = 6.0
    width: float = 3.0


@dataclass(frozen=True)
class Dart:
    """A dart restored from the template: its two legs (opening -> point), the point and a drill hole."""

    legs: tuple[np.ndarray, np.ndarray]
    apex: np.ndarray
    drill: np.ndarray
    segments: tuple[str, str]


@dataclass(frozen=True)
class Placement:
    """Where a piece sits on the garment: GarmentCode's translation (mm) and xyz Euler rotation (degrees)."""

    translation: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rotation: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Piece:
    """A pattern piece ready for export.

    Attributes
    ----------
    name : str
    segments : tuple of Segment
        The closed sew line, counter-clockwise, each segment starting where the
        previous one ends.
    grain : (2, 2) float64 or None
        Grain line start and end (mm); None draws it along the piece's y axis.
    internal_lines : tuple of (k, 2) float64
        Lines drawn but not cut (placement marks, dart legs are added by the exporter).
    cutouts : tuple of (k, 2) float64
        Sew lines of holes inside the piece (closed loops), cut out with the seam allowance.
    darts : tuple of Dart
    notches : tuple of Notch
        Filled by :func:`place_notches`.
    quantity : int
        How many to cut (2 for a mirrored pair).
    mirrored_pair : bool
        Cut one of them mirrored ("cut 1 pair").
    size, material, category : str
    placement : Placement or None
        3D placement on the garment (for the GarmentCode export).
    source_area : float or None
        Area (mm^2) of the panel this piece was made from, to check against.
    """

    name: str
    segments: tuple[Segment, ...]
    grain: np.ndarray | None = None
    internal_lines: tuple[np.ndarray, ...] = ()
    cutouts: tuple[np.ndarray, ...] = ()
    darts: tuple[Dart, ...] = ()
    notches: tuple[Notch, ...] = ()
    quantity: int = 1
    mirrored_pair: bool = False
    size: str = ""
    material: str = "self"
    category: str = ""
    placement: Placement | None = None
    source_area: float | None = None
    extra: dict = field(default_factory=dict, compare=False)

    def __post_init__(self):
        if not self.segments:
            raise ExportError(f"piece {self.name!r} has no segments")
        names = [s.name for s in self.segments]
        if len(set(names)) != len(names):
            raise ExportError(f"piece {self.name!r}: segment names are not unique")
        for a, b in zip(self.segments, self.segments[1:] + self.segments[:1], strict=True):
            if np.linalg.norm(a.points[-1] - b.points[0]) > 1e-6 * max(1.0, np.abs(a.points).max()):
                raise ExportError(
                    f"piece {self.name!r}: segment {a.name!r} ends at {a.points[-1].round(3).tolist()} "
                    f"but {b.name!r} starts at {b.points[0].round(3).tolist()}"
                )

    @property
    def cut_on_fold(self) -> bool:
        return any(s.fold for s in self.segments)

    def segment(self, name: str) -> Segment:
        for s in self.segments:
            if s.name == name:
                return s
        raise KeyError(f"piece {self.name!r} has no segment {name!r}")

    def replace(self, **changes) -> Piece:
        return dataclasses.replace(self, **changes)


# --------------------------------------------------------------------------- sew line


def sew_line(piece: Piece) -> np.ndarray:
    """The closed sew line (n, 2), without repeating the first point, counter-clockwise."""
    return np.concatenate([s.points[:-1] for s in piece.segments], axis=0)


def corner_indices(piece: Piece) -> np.ndarray:
    """Indices into :func:`sew_line` of the corners (segment starts)."""
    lens = [len(s.points) - 1 for s in piece.segments]
    return np.concatenate([[0], np.cumsum(lens)[:-1]]).astype(np.int64)


def signed_area(points: np.ndarray) -> float:
    """Shoelace area of a closed polygon (n, 2): positive when counter-clockwise."""
    x, y = np.asarray(points, float).T
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def sew_polygon(piece: Piece):
    """The sew line as a shapely Polygon; :class:`ExportError` when it crosses itself."""
    import shapely
    from shapely.geometry import Polygon

    pts = sew_line(piece)
    if len(pts) < 3 or abs(signed_area(pts)) <= 1e-9:
        raise ExportError(f"piece {piece.name!r}: the outline encloses no area")
    poly = Polygon(pts)
    if not poly.is_valid:
        reason = shapely.is_valid_reason(poly)
        raise ExportError(f"piece {piece.name!r}: the outline crosses itself ({reason})")
    return poly


def piece_area(piece: Piece) -> float:
    """Area (mm^2) inside the sew line, holes (cutouts) taken off."""
    return abs(signed_area(sew_line(piece))) - sum(abs(signed_area(h)) for h in piece.cutouts)


def reverse_piece(piece: Piece) -> Piece:
    """The same piece with its loop run the other way (segment order and directions reversed)."""
    segs = []
    for s in reversed(piece.segments):
        beziers = None if s.beziers is None else s.beziers[::-1, ::-1].copy()
        arc = None if s.arc is None else (s.arc[0], s.arc[1], not s.arc[2])
        segs.append(
            dataclasses.replace(
                s, points=s.points[::-1].copy(), beziers=beziers, arc=arc, partner_reversed=not s.partner_reversed
            )
        )
    return piece.replace(segments=tuple(segs))


def oriented(piece: Piece) -> Piece:
    """The piece with a counter-clockwise sew line (reversed if it was clockwise)."""
    return piece if signed_area(sew_line(piece)) > 0 else reverse_piece(piece)


def is_concave(segment: Segment, tolerance: float = 0.02) -> bool:
    """True when the segment curves into the piece (a neckline, an armhole): it bows left of its chord.

    ``tolerance`` is the bow, as a share of the chord, below which a segment counts as straight.
    """
    pts = segment.points
    chord = pts[-1] - pts[0]
    length = float(np.linalg.norm(chord))
    if length <= 1e-9 or len(pts) < 3:
        return False
    rel = pts - pts[0]
    side = (chord[0] * rel[:, 1] - chord[1] * rel[:, 0]) / length  # > 0: left of the chord, inside the piece
    return float(side.max()) > tolerance * length and float(side.mean()) > 0


def allowance_of(segment: Segment, seam_allowance: float, hem_allowance: float) -> float:
    """The allowance (mm) a segment gets.

    Its own when set; 0 on a fold; the hem allowance on an open edge that is
    straight or bows outwards (a hem, a cuff); the seam allowance on seams and
    on concave open edges (necklines, armholes), which cannot be turned up by a
    hem's depth and are finished with a facing or binding instead.
    """
    if segment.fold:
        return 0.0
    if segment.allowance is not None:
        return float(segment.allowance)
    if segment.open_edge and not segment.dart and not is_concave(segment):
        return float(hem_allowance)
    return float(seam_allowance)


# --------------------------------------------------------------------------- cut line


def _fill_darts(piece: Piece) -> list[tuple[np.ndarray, Segment]]:
    """Runs for the cut line, with each dart's two consecutive legs bridged by a straight chord.

    The cut line of a darted piece runs across the dart opening (the wedge is
    marked, not cut out); the allowance there is the seam allowance.
    """
    segs = list(piece.segments)
    n = len(segs)
    index = {s.name: k for k, s in enumerate(segs)}
    first_legs = set()
    for d in piece.darts:
        ia, ib = index.get(d.segments[0]), index.get(d.segments[1])
        if ia is not None and ib is not None and (ia + 1) % n == ib and n > 2:
            first_legs.add(ia)
    # Start the walk at a segment that is not a dart's second leg, so no pair wraps around.
    start = next((k for k in range(n) if (k - 1) % n not in first_legs), 0)
    out: list[tuple[np.ndarray, Segment]] = []
    k = 0
    while k < n:
        i = (start + k) % n
        s = segs[i]
        if i in first_legs and k + 1 < n:
            nxt = segs[(i + 1) % n]
            bridge = np.array([s.points[0], nxt.points[-1]])
            out.append((bridge, dataclasses.replace(s, points=bridge, dart=False, open_edge=False)))
            k += 2
            continue
        out.append((s.points, s))
        k += 1
    return out


def _pt(p):
    from shapely.geometry import Point

    return Point(float(p[0]), float(p[1]))


def _end_tangents(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit tangents at the start and the end of a polyline (first and last chords that have a length)."""
    d = np.diff(points, axis=0)
    lens = np.linalg.norm(d, axis=1)
    ok = np.flatnonzero(lens > 1e-9)
    t0 = d[ok[0]] / lens[ok[0]]
    t1 = d[ok[-1]] / lens[ok[-1]]
    return t0, t1


def _corner_fill(corner, t_in, t_out, a_in, a_out, mitre_limit):
    """The wedge that closes the gap between two allowance strips at a convex corner (or None).

    ``t_in`` is the incoming segment's end tangent, ``t_out`` the outgoing one's
    start tangent; the strips' outer lines are extended until they meet (mitre),
    or joined straight when they meet too far out (bevel) or never (step).
    """
    from shapely.geometry import MultiPoint

    turn = t_in[0] * t_out[1] - t_in[1] * t_out[0]
    if turn <= 1e-9 and float(t_in @ t_out) > 0:
        return None  # a concave corner or straight on: the strips overlap there
    n_in = np.array([t_in[1], -t_in[0]])
    n_out = np.array([t_out[1], -t_out[0]])
    e = corner + a_in * n_in
    s = corner + a_out * n_out
    pts = [corner, e, s]
    det = t_in[0] * (-t_out[1]) - t_in[1] * (-t_out[0])
    if abs(det) > 1e-9:
        u, _ = np.linalg.solve(np.array([t_in, -t_out]).T, s - e)
        m = e + u * t_in
        if np.linalg.norm(m - corner) <= mitre_limit * max(a_in, a_out):
            pts.append(m)
    # The convex hull, not the ring corner-e-m-s: when the allowances differ a lot the
    # mitre point lies beyond one strip's start and that ring would cross itself.
    hull = MultiPoint([tuple(p) for p in pts]).convex_hull
    return hull if hull.geom_type == "Polygon" and hull.area > 1e-9 else None


def cut_polygon(
    piece: Piece,
    seam_allowance: float = DEFAULT_SEAM_ALLOWANCE,
    hem_allowance: float = DEFAULT_HEM_ALLOWANCE,
    mitre_limit: float = 4.0,
):
    """The cut line as a shapely Polygon (see :func:`cut_line`)."""
    import shapely
    from shapely.geometry import LineString, Polygon
    from shapely.ops import unary_union

    if seam_allowance < 0 or hem_allowance < 0:
        raise ExportError(f"seam allowance must be >= 0 mm, got seam {seam_allowance:g} and hem {hem_allowance:g}")
    sew = sew_polygon(piece)
    runs = _fill_darts(piece)
    allow = [allowance_of(s, seam_allowance, hem_allowance) for _, s in runs]
    extent = float(np.ptp(sew_line(piece), axis=0).max())
    if max(allow) > extent:
        raise ExportError(
            f"piece {piece.name!r}: a seam allowance of {max(allow):g} mm collapses the piece: it is larger "
            f"than the whole piece ({extent:.0f} mm across); use a smaller allowance"
        )
    parts = [sew]
    if len(runs) != len(piece.segments):  # darts bridged: the filled outline is part of the cut area
        filled = Polygon(np.concatenate([pts[:-1] for pts, _ in runs]))
        parts.append(filled if filled.is_valid else filled.buffer(0))
    tangents = [_end_tangents(pts) for pts, _ in runs]
    strips = []
    for k, ((pts, _), a) in enumerate(zip(runs, allow, strict=True)):
        strip = None
        if a > 0:
            # single_sided with a negative distance: the right side, outside a counter-clockwise loop.
            # A short segment's strip is round-joined: mitres at its zig-zags would stick out
            # as spikes far past the allowance; round, every point stays within it.
            line = LineString(pts)
            join = "round" if _is_short(line.length, a) else "mitre"
            strip = line.buffer(-a, single_sided=True, join_style=join, mitre_limit=mitre_limit)
            if strip.geom_type == "MultiPolygon":
                strip = max(strip.geoms, key=lambda g: g.area)
            parts.append(strip)
        strips.append(strip if strip is not None and strip.geom_type == "Polygon" else None)
        a_prev = allow[k - 1]
        if a > 0 or a_prev > 0:
            fill = _corner_fill(pts[0], tangents[k - 1][1], tangents[k][0], a_prev, a, mitre_limit)
            if fill is not None:
                parts.append(fill)
    # Grow and shrink by a micrometre: removes the zero-width slivers where strips only touch.
    cut = unary_union(parts).buffer(1e-3, join_style="mitre").buffer(-1e-3, join_style="mitre")
    if cut.geom_type == "MultiPolygon":
        cut = max(cut.geoms, key=lambda g: g.area)
    # Allowances that meet across a gap narrower than both of them (the two ends of a
    # ring-shaped piece) enclose a region that the cut line, which follows the outside,
    # would never go round: the piece would come out whole where it must be open.
    enclosed = [Polygon(ring) for ring in cut.interiors]
    if any(h.area > (2 * max(allow)) ** 2 for h in enclosed):
        raise ExportError(
            f"piece {piece.name!r}: its seam allowances of {max(allow):g} mm meet across a gap in the piece "
            "narrower than two allowances (the ends of a ring-shaped piece, say), so it cannot be cut in one "
            "piece with them; use a smaller allowance or widen the gap"
        )
    cut = shapely.geometry.polygon.orient(Polygon(cut.exterior), 1.0)
    # A collapsed allowance: where it is larger than the radius of a concave curve
    # (or than a narrow piece), a segment's own allowance line folds over itself: the
    # point one allowance out from the sew line is nearer than that to another part of
    # the same segment.  (Other segments' strips covering it, as across a narrow godet
    # slit, is not a collapse: the cut line simply bridges the slit.)
    for (pts, seg), a in zip(runs, allow, strict=True):
        line = LineString(pts)
        length = line.length
        # A short segment's folded allowance (a step or a notch in an outline where a
        # segmentation zig-zags) is no collapse: its round strip keeps within the
        # allowance and the cut line bridges the step, as a cutter would (model labels
        # on pants_1005_001 left two cuffs out of the cut files over a 14 mm notch and
        # a 23 mm step).
        if a <= 0 or _is_short(length, a):
            continue
        half = min(0.1, a / max(length, 1e-9))  # tangent over +-a of arc: a mesh outline's zig-zags do not count
        folded = 0
        samples = np.linspace(0.1, 0.9, 17)
        for f in samples:
            p = point_at_fraction(pts, f)[0]
            t = point_at_fraction(pts, min(f + half, 1.0))[0] - point_at_fraction(pts, max(f - half, 0.0))[0]
            t = t / max(np.linalg.norm(t), 1e-12)
            q = _pt(p + a * np.array([t[1], -t[0]]))
            # Folded: the point one allowance out lies nearer than that to a *nearby* part of
            # the line (within 4 allowances of arc); the far leg of a slit does not count.
            folded += line.distance(q) < 0.8 * a and abs(line.project(q) - f * length) < 4 * a
        # A fold at one sharp point (a slit's tip) is bridged like any slit; a collapse
        # folds the allowance line along a good part of the segment.
        if folded >= 0.3 * len(samples):
            raise ExportError(
                f"piece {piece.name!r}: a seam allowance of {a:g} mm collapses along segment {seg.name!r} "
                "(its allowance line folds over itself: the allowance is larger than the curve's radius "
                "or the piece's width, or the outline zig-zags where a segmentation went wrong); use a smaller "
                "allowance or mend the segmentation"
            )
    return cut


def cut_line(
    piece: Piece,
    seam_allowance: float = DEFAULT_SEAM_ALLOWANCE,
    hem_allowance: float = DEFAULT_HEM_ALLOWANCE,
    mitre_limit: float = 4.0,
) -> np.ndarray:
    """The cut line: every segment pushed out by its allowance, neighbours meeting in a mitre.

    Each segment's allowance is a one-sided shapely buffer of its sew line; at
    convex corners a wedge extends both allowance lines until they meet (a sharp
    mitre as on a hand-drafted pattern), bevelled when that point is farther than
    ``mitre_limit`` times the larger allowance, and a step where parallel
    neighbours have different allowances.  The union of the sew area and these
    strips is the cut area; its outline is the cut line (concave corners come out
    mitred because the strips overlap there).  Dart wedges are bridged.

    Returns
    -------
    (m, 2) float64
        Closed cut line (first point not repeated), counter-clockwise.

    Raises
    ------
    ExportError
        When the outline crosses itself, or an allowance is so large that the
        offset collapses: the allowance line folds over itself along 30 % or more
        of a segment (the allowance exceeds a concave curve's radius; a segment no
        longer than SHORT_SEGMENT_ALLOWANCES allowances and SHORT_SEGMENT_MM, a step
        or a notch, is bridged instead), or the allowance is larger than the whole
        piece.
    """
    cut = cut_polygon(piece, seam_allowance, hem_allowance, mitre_limit)
    return np.asarray(cut.exterior.coords)[:-1]


# --------------------------------------------------------------------------- notches


def _notch(seg: Segment, fraction: float, kind: str, depth: float, width: float) -> Notch:
    pos, tan = point_at_fraction(seg.points, fraction)
    inward = np.array([-tan[1], tan[0]])  # left of a counter-clockwise loop is inside
    return Notch(seg.name, float(fraction), pos, inward, kind, float(depth), float(width))


def seam_fractions(length_a: float, length_b: float, spacing: float) -> np.ndarray:
    """Notch fractions for one seam, the same on both sides: both ends plus evenly spaced inner points.

    The number of inner notches comes from the longer side, so eased and gathered
    seams get the same notches at the same fractions on both partners.
    """
    longest = max(length_a, length_b)
    n = int(np.floor(longest / spacing)) if spacing > 0 else 0
    return np.linspace(0.0, 1.0, n + 2) if n >= 1 else np.array([0.0, 1.0])


def place_notches(
    pieces: list[Piece],
    kind: str = "slit",
    depth: float = 6.0,
    width: float = 3.0,
    spacing: float = 150.0,
    ends: bool = True,
) -> list[Piece]:
    """Notches at the ends of every sewn segment and at matching fractions along long seams.

    Parameters
    ----------
    pieces : list of Piece
    kind : one of :data:`NOTCH_KINDS`
    depth, width : float
        Notch size in mm.
    spacing : float
        A seam longer than this (mm, on its longer side) gets inner notches
        about this far apart, at the same fraction of length on both partners.
    ends : bool
        Put notches at both ends of each sewn segment.

    Returns
    -------
    list of Piece
        The pieces with ``notches`` set (in segment order, then fraction).
    """
    if kind not in NOTCH_KINDS:
        raise ExportError(f"notch kind must be one of {', '.join(NOTCH_KINDS)}, got {kind!r}")
    if depth <= 0:
        raise ExportError(f"notch depth must be > 0 mm, got {depth}")
    by_name = {p.name: p for p in pieces}
    out = []
    for piece in pieces:
        notches = []
        names = [s.name for s in piece.segments]
        for k, seg in enumerate(piece.segments):
            if not seg.sewn:
                continue
            if seg.partner[0] == piece.name:
                # A dart leg: one notch at the dart's opening, cut along the leg
                # (the cut line bridges the dart there), marking where the legs meet.
                nxt = names[(k + 1) % len(names)]
                opening_first = seg.partner[1] == nxt
                f = 0.0 if opening_first else 1.0
                pos = seg.points[0] if opening_first else seg.points[-1]
                apex = seg.points[-1] if opening_first else seg.points[0]
                along = (apex - pos) / max(np.linalg.norm(apex - pos), 1e-12)
                notches.append(Notch(seg.name, f, pos.copy(), along, kind, float(depth), float(width)))
                continue
            other = None
            pname, sname = seg.partner
            if pname in by_name:
                try:
                    other = by_name[pname].segment(sname)
                except KeyError:
                    other = None
            fr = seam_fractions(seg.length, other.length if other is not None else seg.length, spacing)
            if not ends:
                fr = fr[1:-1]
            for f in fr:
                notches.append(_notch(seg, f, kind, depth, width))
        out.append(piece.replace(notches=tuple(notches)))
    return out


def notch_cut_point(notch: Notch, allowance: float) -> np.ndarray:
    """Where a notch meets the cut line: out from the sew line by the segment's allowance."""
    return notch.position - allowance * notch.inward


def notch_shapes(notch: Notch, allowance: float) -> list[np.ndarray]:
    """Polylines that draw a notch, starting on the cut line and pointing into the piece.

    slit: one line; V: open triangle; T: slit with a cross bar at its end;
    castle: open rectangle; check: right-angled V (one side perpendicular);
    U: rectangle with a round end.
    """
    base = notch_cut_point(notch, allowance)
    n = notch.inward
    t = np.array([n[1], -n[0]])
    d, w = notch.depth, notch.width / 2.0
    tip = base + d * n
    if notch.kind == "slit":
        return [np.array([base, tip])]
    if notch.kind == "V":
        return [np.array([base - w * t, tip, base + w * t])]
    if notch.kind == "T":
        return [np.array([base, tip]), np.array([tip - w * t, tip + w * t])]
    if notch.kind == "castle":
        return [np.array([base - w * t, tip - w * t, tip + w * t, base + w * t])]
    if notch.kind == "check":
        return [np.array([base, tip, base + 2 * w * t])]
    # U: straight sides, a half circle at the end.
    ang = np.linspace(np.pi, 0.0, 9)
    centre = base + (d - w) * n
    arc = centre[None] + w * (np.cos(ang)[:, None] * t[None] + np.sin(ang)[:, None] * n[None])
    return [np.concatenate([[base - w * t], arc, [base + w * t]])]


# --------------------------------------------------------------------------- grain, darts


def grain_line(piece: Piece, direction=None) -> np.ndarray:
    """Grain line (2, 2): the piece's own, else a line along ``direction`` (default +y) through
    the centroid, over 60 % of the piece's extent that way."""
    if piece.grain is not None and direction is None:
        return np.asarray(piece.grain, float)
    u = np.array([0.0, 1.0]) if direction is None else np.asarray(direction, float)
    u = u / max(np.linalg.norm(u), 1e-12)
    pts = sew_line(piece)
    poly = sew_polygon(piece)
    c = (
        np.asarray(poly.representative_point().coords)[0]
        if not poly.contains(poly.centroid)
        else np.asarray(poly.centroid.coords)[0]
    )
    h = float(np.ptp(pts @ u))
    return np.array([c - 0.3 * h * u, c + 0.3 * h * u])


def make_dart(piece: Piece, leg_in: str, leg_out: str, drill_setback: float = 10.0) -> Dart:
    """A dart from two consecutive segments: ``leg_in`` runs to the point, ``leg_out`` away from it.

    The drill hole sits on the dart's centre line ``drill_setback`` mm from the
    point towards the opening, inside the dart so it is hidden once sewn.
    """
    a = piece.segment(leg_in)
    b = piece.segment(leg_out)
    apex = a.points[-1]
    if np.linalg.norm(b.points[0] - apex) > 1e-6:
        raise ExportError(f"piece {piece.name!r}: dart legs {leg_in!r} and {leg_out!r} do not meet at a point")
    mid = 0.5 * (a.points[0] + b.points[-1])
    axis = mid - apex
    length = np.linalg.norm(axis)
    drill = apex + (min(drill_setback, 0.5 * length) / max(length, 1e-12)) * axis
    return Dart((a.points[::-1].copy(), b.points.copy()), apex.copy(), drill, (leg_in, leg_out))


# --------------------------------------------------------------------------- pairs and folds


def _mirror_name(name: str) -> str | None:
    for a, b in (("left", "right"), ("right", "left"), ("Left", "Right"), ("Right", "Left")):
        if a in name:
            return name.replace(a, b, 1)
    return None


def _shape_signature(piece: Piece) -> np.ndarray:
    lens = np.array(sorted(s.length for s in piece.segments))
    return np.concatenate([[abs(signed_area(sew_line(piece)))], lens])


def mirrored_pairs(pieces: list[Piece], rtol: float = 0.03) -> list[tuple[str, str]]:
    """Pairs of pieces that are mirror images: left/right names, and area and sorted segment
    lengths equal within ``rtol`` (a flattening leaves the two halves a little different)."""
    by = {p.name: p for p in pieces}
    pairs, used = [], set()
    for p in pieces:
        other = _mirror_name(p.name)
        if other is None or other not in by or p.name in used or other in used:
            continue
        q = by[other]
        sa, sb = _shape_signature(p), _shape_signature(q)
        if len(sa) == len(sb) and np.allclose(sa, sb, rtol=rtol, atol=1.0):
            pairs.append((p.name, other))
            used.update((p.name, other))
    return pairs


def chord_deviation(points: np.ndarray) -> float:
    """How far (mm) a polyline strays from the chord between its ends."""
    chord = points[-1] - points[0]
    u = chord / max(float(np.linalg.norm(chord)), 1e-12)
    rel = points - points[0]
    return float(np.abs(u[0] * rel[:, 1] - u[1] * rel[:, 0]).max())


def _straight_enough(points: np.ndarray, share: float = 0.005) -> tuple[float, bool]:
    """How far (mm) a polyline strays from its chord, and whether that is within ``share`` of its length."""
    dev = chord_deviation(points)
    return dev, dev <= max(0.5, share * float(np.linalg.norm(points[-1] - points[0])))


def fold_candidates(pieces: list[Piece]) -> list[tuple[str, str]]:
    """(piece, segment) of every mirrored pair of halves sewn together along a straight centre line.

    These are the halves :func:`join_on_fold` can turn into one piece cut on the fold.
    """
    by = {p.name: p for p in pieces}
    out = []
    for a, b in mirrored_pairs(pieces):
        for s in by[a].segments:
            if s.partner is None or s.partner[0] != b:
                continue
            if _straight_enough(s.points)[1]:
                out.append((a, s.name))
                break
    return out


def pair_mirrored(pieces: list[Piece], pairs: list[tuple[str, str]] | None = None) -> list[Piece]:
    """Export each mirrored pair once: the first piece with quantity 2, "cut 1 pair".

    Seam partners that pointed at the dropped piece are left as they are (they
    still name a real piece of the garment), so notches are placed before pairing.
    """
    pairs = mirrored_pairs(pieces) if pairs is None else pairs
    drop = {b for _, b in pairs}
    keep = {a for a, _ in pairs}
    out = []
    for p in pieces:
        if p.name in drop:
            continue
        if p.name in keep:
            base = p.name
            for word in ("left_", "right_", "_left", "_right", "left", "right"):
                base = base.replace(word, "")
            p = p.replace(quantity=2 * p.quantity, mirrored_pair=True, extra={**p.extra, "pair_of": base or p.name})
        out.append(p)
    return out


def join_on_fold(pieces: list[Piece], piece: str, segment: str) -> list[Piece]:
    """Join two halves that meet at a straight centre line into one piece cut on the fold.

    ``piece``'s ``segment`` must be straight and sewn to a segment of its mirror
    half. The result keeps ``piece`` with that segment as the fold line
    (allowance 0, not notched) and drops the other half; seams of other
    pieces that ran to the dropped half now name ``piece``.
    """
    by = {p.name: p for p in pieces}
    if piece not in by:
        raise ExportError(f"join_on_fold: no piece {piece!r}")
    half = by[piece]
    seg = half.segment(segment)
    if seg.partner is None:
        raise ExportError(f"join_on_fold: {piece}/{segment} is not sewn to another half")
    other_name = seg.partner[0]
    if other_name == piece or other_name not in by:
        raise ExportError(f"join_on_fold: {piece}/{segment} is sewn to {other_name!r}, not to a second half")
    dev, ok = _straight_enough(seg.points)
    if not ok:
        raise ExportError(f"join_on_fold: {piece}/{segment} is not straight ({dev:.1f} mm off its chord)")
    other = by[other_name]
    if abs(abs(signed_area(sew_line(other))) - abs(signed_area(sew_line(half)))) > 0.03 * abs(
        signed_area(sew_line(half))
    ):
        raise ExportError(f"join_on_fold: {piece!r} and {other_name!r} are not mirror halves (areas differ)")
    names = _mirror_segment_map(half, seg, other, by[other_name].segment(seg.partner[1]))
    segs = tuple(
        dataclasses.replace(s, fold=True, partner=None, open_edge=False, allowance=0.0) if s.name == segment else s
        for s in half.segments
    )
    base = piece
    for word in ("left_", "right_", "_left", "_right"):
        base = base.replace(word, "")
    joined = half.replace(segments=segs, name=base, extra={**half.extra, "joined": (piece, other_name)})
    # A fold runs on the straight grain: the grain line turns parallel to it.
    chord = seg.points[-1] - seg.points[0]
    old = grain_line(half)
    if float(chord @ (old[1] - old[0])) < 0:
        chord = -chord
    joined = joined.replace(grain=grain_line(joined.replace(grain=None), chord))
    out = []
    for p in pieces:
        if p.name == other_name:
            continue
        if p.name == piece:
            out.append(joined)
            continue
        # Seams to either half now go to the joined piece; the dropped half's
        # segments are renamed to their mirror images on the kept half.
        new = []
        for s in p.segments:
            if s.partner is not None and s.partner[0] == piece:
                s = dataclasses.replace(s, partner=(base, s.partner[1]))
            elif s.partner is not None and s.partner[0] == other_name and s.partner[1] in names:
                s = dataclasses.replace(s, partner=(base, names[s.partner[1]]), partner_reversed=not s.partner_reversed)
            new.append(s)
        out.append(p.replace(segments=tuple(new)))
    return out


def _mirror_segment_map(half: Piece, seg: Segment, other: Piece, other_seg: Segment) -> dict[str, str]:
    """Which segment of ``half`` each segment of its mirror half ``other`` corresponds to.

    ``other`` is reflected across its centre segment's line and moved so the
    centre segments coincide (trying both ways round); each segment then maps to
    the segment of ``half`` with the nearest arc-length midpoint.
    """

    def mid(s: Segment) -> np.ndarray:
        return point_at_fraction(s.points, 0.5)[0]

    o0, o1 = other_seg.points[0], other_seg.points[-1]
    u = (o1 - o0) / max(np.linalg.norm(o1 - o0), 1e-12)
    refl = 2 * np.outer(u, u) - np.eye(2)  # reflection across the centre line through o0

    def transform(dst_a, dst_b):
        # Reflect about the centre line (o0 stays, o1 - o0 keeps its direction), then
        # turn and move so that o0 lands on dst_a and o1 on dst_b.
        ang = np.arctan2(*(dst_b - dst_a)[::-1]) - np.arctan2(*(o1 - o0)[::-1])
        rot = np.array([[np.cos(ang), -np.sin(ang)], [np.sin(ang), np.cos(ang)]])
        return lambda x: (np.asarray(x) - o0) @ refl.T @ rot.T + dst_a

    h0, h1 = seg.points[0], seg.points[-1]
    best, best_cost = {}, np.inf
    for dst_a, dst_b in ((h0, h1), (h1, h0)):
        f = transform(dst_a, dst_b)
        mids_h = np.array([mid(s) for s in half.segments])
        mapping, cost = {}, 0.0
        for s in other.segments:
            d = np.linalg.norm(mids_h - f(mid(s)), axis=1)
            j = int(np.argmin(d))
            mapping[s.name] = half.segments[j].name
            cost += float(d[j])
        if cost < best_cost:
            best, best_cost = mapping, cost
    return best


def to_units(value_mm: float, units: str) -> float:
    """A length in mm expressed in ``units`` (mm, cm or inch)."""
    if units not in UNITS:
        raise ExportError(f"units must be one of {', '.join(UNITS)}, got {units!r}")
    return value_mm / UNITS[units]

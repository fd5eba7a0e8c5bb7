"""The patch stitching graph (PSG) matched onto a labelled mesh: what flattening consumes.

This module is the contract between :mod:`garment_studio.pattern` (which builds
a :class:`PSGMatch` from a labelled garment and a template) and
:mod:`garment_studio.flatten` (which turns it into 2D pieces).  Plain frozen
dataclasses over numpy arrays.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class BoundarySegment:
    """One run of a panel's boundary between two corners.

    Attributes
    ----------
    panel : str
        Canonical name of the panel the segment belongs to.
    name : str
        Segment name, unique within the panel (template's name when matched).
    kind : {"straight", "curve"}
    vertices : (k,) int64
        Garment vertex indices along the boundary loop, both corner vertices
        included, in loop order (the panel's surface to the left).
    n_control : int
        Control points of the cubic B-spline for a curve (0 for straight).
    open_edge : bool
        True for a hem, neckline, cuff or other unsewn edge.
    partner : tuple of (str, str), optional
        (panel, segment) sewn to this one; None for an open edge.
    reversed_partner : bool
        True when the partner runs the opposite way along the seam (the usual case
        for two panels whose surfaces lie on opposite sides of the seam).
    ease : float
        Length of this side over the partner's side (1.0 for a plain seam).
    direction : tuple of (float, float), optional
        The matched template segment's unit chord (first corner to last) in the
        template panel's pattern frame, grain along +y; flattening turns the
        piece so its segments point this way.  None when no template segment
        matched (or the template has no directions).
    """

    panel: str
    name: str
    kind: str
    vertices: np.ndarray
    n_control: int = 0
    open_edge: bool = False
    partner: tuple[str, str] | None = None
    reversed_partner: bool = True
    ease: float = 1.0
    direction: tuple[float, float] | None = None


@dataclass(frozen=True)
class PanelBoundary:
    """A panel of the labelled mesh with its outline split into segments.

    ``label`` is the garment label index; ``segments`` are in loop order and
    together cover the outer boundary loop once.  ``holes`` lists inner loops
    (vertex index arrays) where the panel is not a disk.
    """

    panel: str
    label: int
    segments: tuple[BoundarySegment, ...]
    grain: tuple[float, float, float] | None = None  # 3D warp direction; None: garment up axis
    symmetry_axis: bool = False  # the template says this panel is mirror symmetric in itself
    cut_on_fold: bool = False
    holes: tuple[np.ndarray, ...] = ()


@dataclass(frozen=True)
class SymmetryPair:
    """Two segments that mirror each other: ``inner`` within one panel, or across panels."""

    a: tuple[str, str]  # (panel, segment)
    b: tuple[str, str]
    inner: bool


@dataclass(frozen=True)
class Dart:
    """A dart from the template: two edges of one panel sewn together (closed in 3D)."""

    panel: str
    edges: tuple[str, str]


@dataclass(frozen=True)
class PSGMatch:
    """A labelled garment's PSG matched to a template.

    ``panels`` maps canonical panel name to its :class:`PanelBoundary`.
    ``problems`` are mismatches in a pattern maker's words ("panel 'left sleeve
    front' is missing"), empty when the match is clean.
    ``labels`` (m,) int64 are the per-face labels the match was built on when
    they differ from the garment's (the extraction gave stray pieces of a label
    to the panel around them); None means the garment's own labels.  Select a
    panel's faces with ``match.labels if match.labels is not None else garment.labels``.
    """

    template: str
    panels: dict[str, PanelBoundary]
    symmetric_pairs: tuple[SymmetryPair, ...] = ()
    darts: tuple[Dart, ...] = ()
    problems: tuple[str, ...] = ()
    similarity: float | None = None  # structural similarity, 0-100 %
    isomorphic: bool | None = None
    extra: dict = field(default_factory=dict)
    labels: np.ndarray | None = None

    def segment(self, panel: str, name: str) -> BoundarySegment:
        for seg in self.panels[panel].segments:
            if seg.name == name:
                return seg
        raise KeyError(f"panel {panel!r} has no segment {name!r}")

"""Garment templates: an exemplar's patch stitching graph (PSG), as small readable JSON.

Format (``"format": "garment-studio-template"``, ``"version": 2``)::

    {
      "format": "garment-studio-template", "version": 2,
      "name": "tshirt", "garment_type": "top", "description": "...", "source": "spec_0071",
      "panels": [
        {"id": "torso_front_left", "name": "torso front left", "label": "torso_front_left",
         "grain": [0, 1], "symmetry_axis": false, "cut_on_fold": false, "optional": false,
         "boundary": [
           {"name": "e0", "kind": "straight", "open": true, "length": 40.6, "direction": [-1.0, 0.0]},
           {"name": "e1", "kind": "curve", "n_control": 4, "length": 21.2, "direction": [0.3, 0.954],
            "role": "left_armhole"},
           ...]}],
      "seams": [{"a": "torso_front_left.e1", "b": "sleeve_left_front.e3", "reversed": true, "ease": 1.0}],
      "darts": [{"panel": "torso_front_left", "edges": ["e4", "e5"]}],
      "symmetric": [{"a": "sleeve_left_front", "b": "sleeve_right_front"},
                    {"a": "torso_front_left.e1", "b": "torso_front_right.e9"}]
    }

* ``boundary`` is the panel's outline as an ordered cycle of segments, in the
  direction the mesh's boundary loop runs (panel surface to the left in the
  face orientation; this is the order of a GarmentCode panel's edges).
  ``kind`` is ``straight`` or ``curve`` (``n_control``: control points of its
  cubic B-spline); ``open`` marks a hem, neckline, cuff or other unsewn edge;
  ``length`` is the exemplar's length in cm (used to place corners, optional);
  ``direction`` (optional, version 2) is the unit chord from the segment's first
  corner to its last in the panel's pattern frame, the frame ``grain`` is given
  in, with the outline running counter-clockwise as a flattened piece's does (an
  exemplar whose outline runs clockwise, a GarmentCode back panel drawn as seen
  from the front, is mirrored across its vertical): flattening turns each piece
  so its segments point the way the template's do, which puts a sleeve's or a
  collar's grain where the exemplar has it instead of along the garment's up axis;
  ``role`` is a free note (GarmentCode's edge label).  Dart edges are boundary
  segments too (the 2D pattern has the wedge); in the welded 3D mesh they are
  closed, which ``darts`` records.
* ``seams`` join ``panel.segment`` to ``panel.segment``.  ``reversed``: the two
  sides run opposite ways along the seam (always so for two panels sewn right
  side to right side in a consistently oriented mesh).  ``ease`` is the length of
  side ``a`` over side ``b`` (1.0 plain, gathers much more).
* ``symmetric`` lists mirror pairs of panels or of segments.  ``symmetry_axis``
  marks a panel that is mirror symmetric in itself about its grain line.
* ``garment_type`` is one of :data:`GARMENT_TYPES`.

Loading validates everything and raises :class:`TemplateError` naming the bad field.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path

FORMAT = "garment-studio-template"
# Version 2 added the segments' ``direction``; version 1 files still load (without it).
VERSION = 2
GARMENT_TYPES = ("top", "dress", "skirt", "pants", "jumpsuit", "other")
KINDS = ("straight", "curve")


class TemplateError(ValueError):
    """A template that cannot be used; the message names the bad field."""


@dataclass(frozen=True)
class TemplateSegment:
    """One boundary segment of a template panel."""

    name: str
    kind: str
    n_control: int = 0
    open: bool = False
    length: float | None = None
    role: str | None = None
    direction: tuple[float, float] | None = None  # unit chord in the panel's frame (see module doc)


@dataclass(frozen=True)
class TemplatePanel:
    """A template panel; ``id`` is unique in the template, ``label`` the canonical label it matches."""

    id: str
    label: str
    segments: tuple[TemplateSegment, ...]
    name: str = ""
    grain: tuple[float, float] = (0.0, 1.0)
    symmetry_axis: bool = False
    cut_on_fold: bool = False
    optional: bool = False

    def segment(self, name: str) -> TemplateSegment:
        for seg in self.segments:
            if seg.name == name:
                return seg
        raise KeyError(f"panel {self.id!r} has no segment {name!r}")

    def index(self, name: str) -> int:
        return [s.name for s in self.segments].index(name)


@dataclass(frozen=True)
class TemplateSeam:
    """Segment ``a`` (panel id, segment name) sewn to segment ``b``."""

    a: tuple[str, str]
    b: tuple[str, str]
    reversed: bool = True
    ease: float = 1.0


@dataclass(frozen=True)
class TemplateDart:
    panel: str
    edges: tuple[str, str]


@dataclass(frozen=True)
class TemplateSymmetry:
    """Two panels (``segment`` None) or two segments that mirror each other."""

    a: tuple[str, str | None]
    b: tuple[str, str | None]


@dataclass(frozen=True)
class Template:
    """A garment type's exemplar PSG."""

    name: str
    garment_type: str
    panels: tuple[TemplatePanel, ...]
    seams: tuple[TemplateSeam, ...] = ()
    darts: tuple[TemplateDart, ...] = ()
    symmetric: tuple[TemplateSymmetry, ...] = ()
    description: str = ""
    source: str | None = None
    path: str | None = field(default=None, compare=False)

    def panel(self, pid: str) -> TemplatePanel:
        for p in self.panels:
            if p.id == pid:
                return p
        raise KeyError(f"template {self.name!r} has no panel {pid!r}")

    @property
    def panel_ids(self) -> tuple[str, ...]:
        return tuple(p.id for p in self.panels)

    def panel_by_label(self) -> dict[str, TemplatePanel]:
        return {p.label: p for p in self.panels}

    def dart_edges(self) -> set[tuple[str, str]]:
        """(panel, segment) of every dart edge: closed in the welded 3D mesh."""
        return {(d.panel, e) for d in self.darts for e in d.edges}

    def partner_of(self) -> dict[tuple[str, str], tuple[TemplateSeam, bool]]:
        """(panel, segment) -> (seam, True when the segment is side ``a``) for every sewn segment."""
        out = {}
        for seam in self.seams:
            out[seam.a] = (seam, True)
            out[seam.b] = (seam, False)
        return out

    # ------------------------------------------------------------ serialise
    def to_dict(self) -> dict:
        def seg(s: TemplateSegment) -> dict:
            d = {"name": s.name, "kind": s.kind}
            if s.kind == "curve":
                d["n_control"] = s.n_control
            d["open"] = s.open
            if s.length is not None:
                d["length"] = round(float(s.length), 2)
            if s.direction is not None:
                d["direction"] = [round(float(x), 4) for x in s.direction]
            if s.role:
                d["role"] = s.role
            return d

        def ref(r):
            return r[0] if r[1] is None else f"{r[0]}.{r[1]}"

        return {
            "format": FORMAT,
            "version": VERSION,
            "name": self.name,
            "garment_type": self.garment_type,
            "description": self.description,
            "source": self.source,
            "panels": [
                {
                    "id": p.id,
                    "name": p.name or p.id.replace("_", " "),
                    "label": p.label,
                    "grain": [round(float(g), 4) for g in p.grain],
                    "symmetry_axis": p.symmetry_axis,
                    "cut_on_fold": p.cut_on_fold,
                    "optional": p.optional,
                    "boundary": [seg(s) for s in p.segments],
                }
                for p in self.panels
            ],
            "seams": [
                {"a": ref(s.a), "b": ref(s.b), "reversed": s.reversed, "ease": round(float(s.ease), 4)}
                for s in self.seams
            ],
            "darts": [{"panel": d.panel, "edges": list(d.edges)} for d in self.darts],
            "symmetric": [{"a": ref(s.a), "b": ref(s.b)} for s in self.symmetric],
        }

    def to_json(self) -> str:
        """Readable JSON: one line per segment, seam, dart and symmetry."""
        d = self.to_dict()
        head = {k: d[k] for k in ("format", "version", "name", "garment_type", "description", "source")}
        lines = ["{"]
        for k, v in head.items():
            lines.append(f"  {json.dumps(k)}: {json.dumps(v)},")
        lines.append('  "panels": [')
        for i, p in enumerate(d["panels"]):
            meta = {k: v for k, v in p.items() if k != "boundary"}
            lines.append("    " + json.dumps(meta)[:-1] + ', "boundary": [')
            segs = [f"      {json.dumps(s)}" for s in p["boundary"]]
            lines.append(",\n".join(segs))
            lines.append("    ]}" + ("," if i < len(d["panels"]) - 1 else ""))
        lines.append("  ],")
        for key in ("seams", "darts", "symmetric"):
            items = [f"    {json.dumps(x)}" for x in d[key]]
            end = "," if key != "symmetric" else ""
            if items:
                lines.append(f'  "{key}": [\n' + ",\n".join(items) + f"\n  ]{end}")
            else:
                lines.append(f'  "{key}": []{end}')
        lines.append("}")
        return "\n".join(lines) + "\n"

    def save(self, path) -> None:
        from garment_studio.util import atomic_write

        with atomic_write(Path(path), encoding="utf-8") as handle:
            handle.write(self.to_json())


# ------------------------------------------------------------------ loading
def _req(obj: dict, key: str, where: str, types, what: str):
    if not isinstance(obj, dict) or key not in obj:
        raise TemplateError(f"{where}.{key}: missing ({what})")
    value = obj[key]
    if types is not None and (not isinstance(value, types) or isinstance(value, bool) and bool not in _tuple(types)):
        raise TemplateError(f"{where}.{key}: must be {what}, got {json.dumps(value)[:60]}")
    return value


def _tuple(types):
    return types if isinstance(types, tuple) else (types,)


def _opt(obj: dict, key: str, where: str, types, what: str, default):
    if key not in obj or obj[key] is None:
        return default
    return _req(obj, key, where, types, what)


def _parse_ref(text, where: str, panels: dict[str, TemplatePanel], segment_required: bool):
    if not isinstance(text, str) or not text:
        raise TemplateError(f"{where}: must be 'panel' or 'panel.segment', got {json.dumps(text)}")
    pid, _, seg = text.partition(".")
    if pid not in panels:
        raise TemplateError(f"{where}: unknown panel {pid!r}")
    if seg:
        if seg not in {s.name for s in panels[pid].segments}:
            raise TemplateError(f"{where}: panel {pid!r} has no segment {seg!r}")
    elif segment_required:
        raise TemplateError(f"{where}: must name a segment as 'panel.segment', got {text!r}")
    return pid, seg or None


def template_from_dict(data, source: str | None = None) -> Template:
    """Validate a template dictionary and build a :class:`Template`."""
    where = "template"
    if not isinstance(data, dict):
        raise TemplateError(f"{source or where}: not a JSON object")
    fmt = data.get("format")
    if fmt != FORMAT:
        raise TemplateError(f"{where}.format: must be {FORMAT!r}, got {json.dumps(fmt)}")
    version = data.get("version")
    if not isinstance(version, int) or isinstance(version, bool) or version < 1:
        raise TemplateError(f"{where}.version: must be a positive integer, got {json.dumps(version)}")
    if version > VERSION:
        raise TemplateError(f"{where}.version: {version} is newer than this program reads ({VERSION})")
    name = _req(data, "name", where, str, "a string")
    gtype = _req(data, "garment_type", where, str, "a string")
    if gtype not in GARMENT_TYPES:
        raise TemplateError(f"{where}.garment_type: must be one of {', '.join(GARMENT_TYPES)}, got {gtype!r}")
    panels_raw = _req(data, "panels", where, list, "a list of panels")
    if not panels_raw:
        raise TemplateError(f"{where}.panels: must list at least one panel")
    panels: dict[str, TemplatePanel] = {}
    for i, p in enumerate(panels_raw):
        pw = f"panels[{i}]"
        if not isinstance(p, dict):
            raise TemplateError(f"{pw}: must be an object")
        pid = _req(p, "id", pw, str, "a string")
        if not pid or "." in pid:
            raise TemplateError(f"{pw}.id: must be a non-empty name without '.', got {pid!r}")
        if pid in panels:
            raise TemplateError(f"{pw}.id: {pid!r} is used by two panels")
        pw = f"panels[{i}] ({pid})"
        label = _opt(p, "label", pw, str, "a canonical label", pid)
        grain = _opt(p, "grain", pw, list, "a 2D direction [x, y]", [0.0, 1.0])
        if len(grain) != 2 or not all(isinstance(g, (int, float)) and not isinstance(g, bool) for g in grain):
            raise TemplateError(f"{pw}.grain: must be a 2D direction [x, y], got {json.dumps(grain)}")
        if grain[0] == 0 and grain[1] == 0:
            raise TemplateError(f"{pw}.grain: must not be [0, 0]")
        bounds = _req(p, "boundary", pw, list, "a list of segments")
        if len(bounds) < 1:
            raise TemplateError(f"{pw}.boundary: must list at least one segment")
        segs = []
        for j, s in enumerate(bounds):
            sw = f"{pw}.boundary[{j}]"
            if not isinstance(s, dict):
                raise TemplateError(f"{sw}: must be an object")
            sname = _req(s, "name", sw, str, "a string")
            if not sname or "." in sname:
                raise TemplateError(f"{sw}.name: must be a non-empty name without '.', got {sname!r}")
            if sname in {x.name for x in segs}:
                raise TemplateError(f"{sw}.name: {sname!r} is used twice in panel {pid!r}")
            kind = _req(s, "kind", sw, str, "'straight' or 'curve'")
            if kind not in KINDS:
                raise TemplateError(f"{sw}.kind: must be 'straight' or 'curve', got {kind!r}")
            n_control = _opt(s, "n_control", sw, int, "an integer", 4 if kind == "curve" else 0)
            if kind == "curve" and n_control < 3:
                raise TemplateError(f"{sw}.n_control: a curve needs at least 3 control points, got {n_control}")
            length = _opt(s, "length", sw, (int, float), "a length in cm", None)
            if length is not None and length < 0:
                raise TemplateError(f"{sw}.length: must not be negative, got {length}")
            direction = _opt(s, "direction", sw, list, "a 2D unit direction [x, y]", None)
            if direction is not None:
                if len(direction) != 2 or not all(
                    isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in direction
                ):
                    raise TemplateError(f"{sw}.direction: must be a 2D direction [x, y], got {json.dumps(direction)}")
                norm = math.hypot(*direction)
                if not 0.99 < norm < 1.01:
                    raise TemplateError(f"{sw}.direction: must be a unit vector, got {json.dumps(direction)}")
                direction = (float(direction[0]), float(direction[1]))  # rounded in the file: near unit
            segs.append(
                TemplateSegment(
                    name=sname,
                    kind=kind,
                    n_control=int(n_control) if kind == "curve" else 0,
                    open=bool(_opt(s, "open", sw, bool, "true or false", False)),
                    length=None if length is None else float(length),
                    role=_opt(s, "role", sw, str, "a string", None),
                    direction=direction,
                )
            )
        panels[pid] = TemplatePanel(
            id=pid,
            label=label,
            segments=tuple(segs),
            name=_opt(p, "name", pw, str, "a string", ""),
            grain=(float(grain[0]), float(grain[1])),
            symmetry_axis=bool(_opt(p, "symmetry_axis", pw, bool, "true or false", False)),
            cut_on_fold=bool(_opt(p, "cut_on_fold", pw, bool, "true or false", False)),
            optional=bool(_opt(p, "optional", pw, bool, "true or false", False)),
        )
    labels = [p.label for p in panels.values()]
    for i, lab in enumerate(labels):
        if labels.index(lab) != i:
            raise TemplateError(f"panels[{i}].label: {lab!r} is used by two panels")
    seams = []
    used: dict[tuple[str, str], str] = {}
    for i, s in enumerate(_opt(data, "seams", where, list, "a list of seams", [])):
        sw = f"seams[{i}]"
        if not isinstance(s, dict):
            raise TemplateError(f"{sw}: must be an object")
        a = _parse_ref(_req(s, "a", sw, str, "'panel.segment'"), f"{sw}.a", panels, True)
        b = _parse_ref(_req(s, "b", sw, str, "'panel.segment'"), f"{sw}.b", panels, True)
        if a == b:
            raise TemplateError(f"{sw}: sews segment {a[0]}.{a[1]} to itself")
        for side, ref in (("a", a), ("b", b)):
            if ref in used:
                raise TemplateError(f"{sw}.{side}: segment {ref[0]}.{ref[1]} is already sewn in {used[ref]}")
            if panels[ref[0]].segment(ref[1]).open:
                raise TemplateError(f"{sw}.{side}: segment {ref[0]}.{ref[1]} is marked open but is sewn")
            used[ref] = sw
        ease = _opt(s, "ease", sw, (int, float), "a positive number", 1.0)
        if not ease > 0:
            raise TemplateError(f"{sw}.ease: must be a positive number, got {ease}")
        rev = _opt(s, "reversed", sw, bool, "true or false", True)
        seams.append(TemplateSeam(a=a, b=b, reversed=bool(rev), ease=float(ease)))
    darts = []
    for i, d in enumerate(_opt(data, "darts", where, list, "a list of darts", [])):
        dw = f"darts[{i}]"
        pid = _req(d, "panel", dw, str, "a panel id")
        if pid not in panels:
            raise TemplateError(f"{dw}.panel: unknown panel {pid!r}")
        edges = _req(d, "edges", dw, list, "two segment names")
        if len(edges) != 2:
            raise TemplateError(f"{dw}.edges: must be two segment names, got {json.dumps(edges)}")
        for e in edges:
            _parse_ref(f"{pid}.{e}" if isinstance(e, str) else e, f"{dw}.edges", panels, True)
        darts.append(TemplateDart(panel=pid, edges=(edges[0], edges[1])))
    sym = []
    for i, s in enumerate(_opt(data, "symmetric", where, list, "a list of mirror pairs", [])):
        yw = f"symmetric[{i}]"
        a = _parse_ref(_req(s, "a", yw, str, "'panel' or 'panel.segment'"), f"{yw}.a", panels, False)
        b = _parse_ref(_req(s, "b", yw, str, "'panel' or 'panel.segment'"), f"{yw}.b", panels, False)
        sym.append(TemplateSymmetry(a=a, b=b))
    return Template(
        name=name,
        garment_type=gtype,
        panels=tuple(panels.values()),
        seams=tuple(seams),
        darts=tuple(darts),
        symmetric=tuple(sym),
        description=_opt(data, "description", where, str, "a string", ""),
        source=_opt(data, "source", where, str, "a string", None),
        path=source,
    )


def graft(base: Template, donor: Template, panel_ids, **changes) -> Template:
    """``base`` with the ``donor``'s panels ``panel_ids`` sewn on as the donor sews them.

    For a garment no single exemplar shows (GarmentCode's only trousers with cuffs
    and flares below them are a jumpsuit's, with no waistband): the donor's seams
    from a grafted panel to a base panel must land on a base segment of the same
    name that is open, which becomes sewn; the grafted panels' own seams, darts and
    mirror pairs among themselves come along (a mirror pair of a grafted panel and a
    base panel does not).  ``changes`` replace fields of the result (name, ...).
    """
    ids = set(panel_ids)
    if ids & set(base.panel_ids):
        raise TemplateError(f"panels {sorted(ids & set(base.panel_ids))} are in the base template already")
    try:
        grafted = [donor.panel(pid) for pid in panel_ids]
    except KeyError as exc:
        raise TemplateError(str(exc)) from None
    sewn: dict[str, set[str]] = {}
    seams = list(base.seams)
    for seam in donor.seams:
        inside = [side[0] in ids for side in (seam.a, seam.b)]
        if not any(inside):
            continue
        for side, own in zip((seam.a, seam.b), inside, strict=True):
            if own:
                continue
            try:
                seg = base.panel(side[0]).segment(side[1])
            except KeyError as exc:
                raise TemplateError(f"the donor's seam {seam.a} / {seam.b} has no place in the base: {exc}") from None
            if not seg.open or side[1] in sewn.get(side[0], ()):
                raise TemplateError(f"base segment {side[0]}.{side[1]} is sewn already")
            sewn.setdefault(side[0], set()).add(side[1])
        seams.append(seam)
    panels = [
        replace(p, segments=tuple(replace(s, open=False) if s.name in sewn.get(p.id, ()) else s for s in p.segments))
        for p in base.panels
    ]
    return replace(
        base,
        panels=tuple(panels + grafted),
        seams=tuple(seams),
        darts=base.darts + tuple(d for d in donor.darts if d.panel in ids),
        symmetric=base.symmetric + tuple(s for s in donor.symmetric if s.a[0] in ids and s.b[0] in ids),
        **changes,
    )


def load_template(path) -> Template:
    """Read and validate a template file; a bad file raises one-line :class:`TemplateError`."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise TemplateError(f"{path}: cannot read template ({exc.strerror or exc})") from None
    except UnicodeDecodeError as exc:
        raise TemplateError(f"{path}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise TemplateError(f"{path}: not valid JSON (line {exc.lineno}: {exc.msg})") from None
    try:
        return template_from_dict(data, source=str(path))
    except TemplateError as exc:
        raise TemplateError(f"{path}: {exc}") from None


def builtin_template_paths() -> list[Path]:
    from garment_studio.resources import TEMPLATES

    return sorted(TEMPLATES.glob("*.json"))


def builtin_templates() -> list[Template]:
    """Every template shipped in ``resources/templates/``."""
    return [load_template(p) for p in builtin_template_paths()]


def find_template(name_or_path) -> Template:
    """A built-in template by name (``tshirt``) or a template file path."""
    path = Path(str(name_or_path))
    if path.suffix == ".json" or path.exists():
        return load_template(path)
    for p in builtin_template_paths():
        if p.stem == str(name_or_path):
            return load_template(p)
    names = ", ".join(p.stem for p in builtin_template_paths())
    raise TemplateError(f"no template named {name_or_path!r}; built-in templates are {names}")

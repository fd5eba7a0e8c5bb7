"""PDF at full size (a page per piece, or one roll-width sheet) and tiled on A4 / Letter; PNG preview.

Everything is drawn in millimetres at 1:1 (reportlab's canvas scaled by
``mm``), so a length on paper equals the length in the pattern when the
PDF is printed at 100 %.  The tiled PDF opens with an instruction page: a
10 cm x 10 cm test square with a "print at 100 %" note and a map of the tiles.
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass

import numpy as np

from garment_studio.export.drawing import PieceDrawing, layout
from garment_studio.export.piece import ExportError

PAGE_SIZES_MM = {"a4": (210.0, 297.0), "letter": (215.9, 279.4)}
MARGIN_MM = 10.0
OVERLAP_MM = 15.0
TEST_SQUARE_MM = 100.0
PT_PER_MM = 72.0 / 25.4


def _polyline(c, pts, closed: bool) -> None:
    p = c.beginPath()
    pts = np.asarray(pts, float)
    p.moveTo(float(pts[0, 0]), float(pts[0, 1]))
    for x, y in pts[1:]:
        p.lineTo(float(x), float(y))
    if closed:
        p.close()
    c.drawPath(p, stroke=1, fill=0)


def _thin(points: np.ndarray, tolerance: float = 0.02) -> np.ndarray:
    """A closed line with points dropped where that moves it less than ``tolerance`` mm (invisible on paper)."""
    from shapely.geometry import LinearRing

    ring = LinearRing(points).simplify(tolerance, preserve_topology=False)
    out = np.asarray(ring.coords)[:-1]
    return out if len(out) >= 3 else np.asarray(points)


def _draw_piece(c, d: PieceDrawing, offset: np.ndarray, thin: dict | None = None) -> None:
    """Draw one piece in the current (mm) coordinate system, moved by ``offset``."""
    if thin is None:
        thin = {}
    if id(d) not in thin:
        thin[id(d)] = (_thin(d.cut), _thin(d.sew))
    cut, sew = thin[id(d)]
    c.saveState()
    c.translate(float(offset[0]), float(offset[1]))
    c.setLineWidth(0.4)
    c.setStrokeColorRGB(0, 0, 0)
    _polyline(c, cut, True)
    for slash in d.slashes:
        _polyline(c, slash, False)
    c.setLineWidth(0.25)
    c.setDash([3, 1.5])
    c.setStrokeColorRGB(0.12, 0.37, 0.75)
    _polyline(c, sew, True)
    c.setDash()
    c.setStrokeColorRGB(0.75, 0.1, 0.1)
    for n in d.notches:
        for shape in n.shapes:
            _polyline(c, shape, False)
    c.setStrokeColorRGB(0.1, 0.5, 0.1)
    _polyline(c, d.grain, False)
    a, b = d.grain
    u = (b - a) / max(np.linalg.norm(b - a), 1e-9)
    nrm = np.array([-u[1], u[0]])
    _polyline(c, [b - 5 * u + 2.5 * nrm, b, b - 5 * u - 2.5 * nrm], False)
    c.setStrokeColorRGB(0.5, 0.1, 0.6)
    for f in d.fold_lines:
        c.setDash([6, 2, 1, 2])
        _polyline(c, f, False)
        c.setDash()
    c.setStrokeColorRGB(0.35, 0.35, 0.35)
    for line in d.internal_lines:
        _polyline(c, line, False)
    for x, y in d.drill_holes:
        c.circle(float(x), float(y), 1.5, stroke=1, fill=0)
    c.setStrokeColorRGB(0, 0, 0)
    for sew_loop, cut_loop in d.cutouts:
        if cut_loop is not None:
            _polyline(c, cut_loop, True)
        c.setDash([3, 1.5])
        _polyline(c, sew_loop, True)
        c.setDash()
    c.setFillColorRGB(0, 0, 0)
    c.setFont("Helvetica", 5)
    lp = d.label_point
    for i, line in enumerate(d.text):
        c.drawString(float(lp[0]), float(lp[1] - 7 * i), line)
    c.restoreState()


def _canvas(buffer, size_mm):
    from reportlab.pdfgen import canvas

    # Uncompressed content streams: the PDF stays inspectable (and testable).
    return canvas.Canvas(buffer, pagesize=(size_mm[0] * PT_PER_MM, size_mm[1] * PT_PER_MM), pageCompression=0)


def _mm(c) -> None:
    c.scale(PT_PER_MM, PT_PER_MM)


def pdf_full_size(drawings: list[PieceDrawing], roll_width: float | None = None, margin: float = MARGIN_MM) -> bytes:
    """Full-size PDF: one page per piece, or (``roll_width`` in mm) all pieces on one sheet that wide."""
    if not drawings:
        raise ExportError("the pattern has no pieces to export")
    buf = io.BytesIO()
    if roll_width is not None:
        usable = roll_width - 2 * margin
        if usable <= 0:
            raise ExportError(f"roll width {roll_width:g} mm leaves no room inside {margin:g} mm margins")
        offsets = layout(drawings, width=usable)
        lo = np.min([d.bbox[0] + o for d, o in zip(drawings, offsets, strict=True)], axis=0)
        hi = np.max([d.bbox[1] + o for d, o in zip(drawings, offsets, strict=True)], axis=0)
        size = (roll_width, float(hi[1] - lo[1]) + 2 * margin)
        c = _canvas(buf, size)
        _mm(c)
        for d, o in zip(drawings, offsets, strict=True):
            _draw_piece(c, d, o - lo + margin)
        c.showPage()
    else:
        c = None
        for d in drawings:
            lo, hi = d.bbox
            size = (float(hi[0] - lo[0]) + 2 * margin, float(hi[1] - lo[1]) + 2 * margin)
            if c is None:
                c = _canvas(buf, size)
            else:
                c.setPageSize((size[0] * PT_PER_MM, size[1] * PT_PER_MM))
            _mm(c)
            _draw_piece(c, d, -lo + margin)
            c.showPage()
    c.save()
    return buf.getvalue()


def _row_name(i: int) -> str:
    name = ""
    i += 1
    while i:
        i, r = divmod(i - 1, 26)
        name = chr(65 + r) + name
    return name


@dataclass(frozen=True)
class TileGrid:
    """How the pattern sheet splits into pages.

    ``offsets`` place the pieces on the sheet (mm); ``origin`` is the sheet's
    top-left corner (the sheet runs right and down from it); neighbouring pages
    are ``step`` apart (printable size minus overlap); ``pages`` lists the
    (row, column) of every page that shows some of the pattern (blank pages
    are not printed).
    """

    offsets: list
    origin: np.ndarray
    step: np.ndarray
    printable: np.ndarray
    rows: int
    cols: int
    pages: tuple[tuple[int, int], ...]


def _grid_for(drawings, offsets, printable, step, overlap, polys):
    import shapely
    from shapely.geometry import box

    lo = np.min([d.bbox[0] + o for d, o in zip(drawings, offsets, strict=True)], axis=0)
    hi = np.max([d.bbox[1] + o for d, o in zip(drawings, offsets, strict=True)], axis=0)
    size = hi - lo
    cols = max(1, math.ceil(max(size[0] - overlap, 1e-9) / step[0]))
    rows = max(1, math.ceil(max(size[1] - overlap, 1e-9) / step[1]))
    origin = np.array([lo[0], hi[1]])
    placed = [shapely.affinity.translate(p, float(o[0]), float(o[1])) for p, o in zip(polys, offsets, strict=True)]
    for p in placed:
        shapely.prepare(p)
    pages = []
    for r in range(rows):
        for c in range(cols):
            x0, y1 = origin[0] + c * step[0], origin[1] - r * step[1]
            window = box(x0, y1 - printable[1], x0 + printable[0], y1)
            if any(p.intersects(window) for p in placed):
                pages.append((r, c))
    return TileGrid(offsets, origin, step, printable, rows, cols, tuple(pages))


def tile_grid(
    drawings: list[PieceDrawing], page: str = "a4", overlap: float = OVERLAP_MM, margin: float = MARGIN_MM
) -> TileGrid:
    """Lay the pieces out for ``page`` and split the sheet into pages.

    The sheet width is chosen among whole numbers of page columns to print
    the fewest pages that carry any of the pattern.
    """
    import shapely.affinity  # noqa: F401  (used by _grid_for)
    from shapely.geometry import Polygon

    if page not in PAGE_SIZES_MM:
        raise ExportError(f"tile page must be one of {', '.join(PAGE_SIZES_MM)}, got {page!r}")
    pw, ph = PAGE_SIZES_MM[page]
    printable = np.array([pw - 2 * margin, ph - 2 * margin - 8.0])  # 8 mm strip for the page label
    step = printable - overlap
    polys = [Polygon(_thin(d.cut, 0.5)) for d in drawings]
    widest = max(float(d.bbox[1][0] - d.bbox[0][0]) for d in drawings)
    total = sum(float(np.prod(d.bbox[1] - d.bbox[0])) for d in drawings)
    first = max(1, math.ceil((widest - overlap) / step[0]))
    guess = max(first, round(math.sqrt(total) / step[0]))
    best = None
    for cols in sorted(set(range(first, max(first, guess) + 3))):
        width = cols * step[0] + overlap - 1e-6
        try:
            grid = _grid_for(drawings, layout(drawings, width=width), printable, step, overlap, polys)
        except ExportError:
            continue
        if best is None or len(grid.pages) < len(best.pages):
            best = grid
    return best


def pdf_tiled(
    drawings: list[PieceDrawing], page: str = "a4", overlap: float = OVERLAP_MM, margin: float = MARGIN_MM
) -> bytes:
    """Tiled PDF for home printers: an instruction page, then the sheet cut into overlapping pages.

    Each page is labelled with its grid position (row letter, column number:
    "B3"), shows where its neighbours overlap it (dashed lines ``overlap`` mm
    in from the right and bottom edges) and carries cross-hair alignment marks
    at fixed sheet positions, which print on every page they fall on, so
    neighbouring pages are lined up by laying one's marks over the other's.
    """
    if not drawings:
        raise ExportError("the pattern has no pieces to export")
    grid = tile_grid(drawings, page, overlap, margin)
    offsets, origin, step, printable, rows, cols = (
        grid.offsets,
        grid.origin,
        grid.step,
        grid.printable,
        grid.rows,
        grid.cols,
    )
    printed = set(grid.pages)
    pw, ph = PAGE_SIZES_MM[page]
    buf = io.BytesIO()
    c = _canvas(buf, (pw, ph))
    c.setTitle("garment-studio tiled pattern")
    # Instruction page: test square, note, tile map.
    _mm(c)
    c.setFont("Helvetica-Bold", 6)
    c.drawString(margin, ph - margin - 6, "Print at 100 % (actual size, no scaling, no 'fit to page').")
    c.setFont("Helvetica", 4)
    c.drawString(margin, ph - margin - 12, "Check: the square below must measure exactly 10 cm x 10 cm.")
    c.drawString(
        margin,
        ph - margin - 17,
        f"Then trim or fold each page on its dashed lines ({overlap:g} mm overlap) and tape pages",
    )
    c.drawString(
        margin,
        ph - margin - 21,
        "together so the cross-hair marks lie on top of each other. Pages run A1, A2 ... left to right;",
    )
    c.drawString(margin, ph - margin - 25, "blank pages (dotted in the map below) are left out.")
    sx, sy = margin, ph - margin - 34 - TEST_SQUARE_MM
    c.setLineWidth(0.3)
    c.rect(sx, sy, TEST_SQUARE_MM, TEST_SQUARE_MM, stroke=1, fill=0)
    c.setFont("Helvetica", 5)
    c.drawCentredString(sx + TEST_SQUARE_MM / 2, sy + TEST_SQUARE_MM / 2, "10 cm x 10 cm")
    # Tile map
    map_w = pw - 2 * margin
    map_h = sy - margin - 10
    scale = min(map_w / (cols * step[0] + overlap), map_h / (rows * step[1] + overlap))
    c.saveState()
    c.translate(margin, sy - 8)
    c.setFont("Helvetica", 3)
    for r in range(rows):
        for col in range(cols):
            x = col * step[0] * scale
            y = -(r * step[1] + printable[1]) * scale
            blank = (r, col) not in printed
            if blank:
                c.setDash([1, 1])
            c.rect(x, y, printable[0] * scale, printable[1] * scale, stroke=1, fill=0)
            c.setDash()
            c.drawString(x + 1, y + 1, f"{_row_name(r)}{col + 1}")
    c.scale(scale, scale)
    c.translate(-origin[0], -origin[1])
    c.setLineWidth(0.3 / scale)
    for d, o in zip(drawings, offsets, strict=True):
        _polyline(c, d.cut + o, True)
    c.restoreState()
    c.showPage()

    n_pages = len(grid.pages)
    thin: dict = {}
    for number, (r, col) in enumerate(grid.pages, start=2):
        _mm(c)
        # Sheet window of this page: x0..x0+printable[0], y1-printable[1]..y1 (sheet y runs up).
        x0 = origin[0] + col * step[0]
        y1 = origin[1] - r * step[1]
        px, py = margin, margin + 8.0  # lower-left of the printable area on paper
        c.saveState()
        p = c.beginPath()
        p.rect(px, py, printable[0], printable[1])
        c.clipPath(p, stroke=0, fill=0)
        c.translate(px - x0, py + printable[1] - y1)
        for d, o in zip(drawings, offsets, strict=True):
            lo, hi = d.bbox[0] + o, d.bbox[1] + o
            # Only the pieces this page shows (the clip would hide the rest anyway).
            if hi[0] >= x0 and lo[0] <= x0 + printable[0] and hi[1] >= y1 - printable[1] and lo[1] <= y1:
                _draw_piece(c, d, o, thin)
        # Alignment marks at fixed sheet positions (every half step).
        c.setStrokeColorRGB(0, 0, 0)
        c.setLineWidth(0.2)
        for gx in np.arange(origin[0], origin[0] + (cols + 1) * step[0], step[0] / 2):
            for gy in np.arange(origin[1], origin[1] - (rows + 1) * step[1], -step[1] / 2):
                if x0 - 5 <= gx <= x0 + printable[0] + 5 and y1 - printable[1] - 5 <= gy <= y1 + 5:
                    c.line(gx - 4, gy, gx + 4, gy)
                    c.line(gx, gy - 4, gx, gy + 4)
                    c.circle(gx, gy, 2, stroke=1, fill=0)
        c.restoreState()
        # Overlap lines and the printable border.
        c.setLineWidth(0.15)
        c.setStrokeColorRGB(0.5, 0.5, 0.5)
        c.rect(px, py, printable[0], printable[1], stroke=1, fill=0)
        c.setDash([2, 2])
        if col + 1 < cols:
            c.line(px + printable[0] - overlap, py, px + printable[0] - overlap, py + printable[1])
        if r + 1 < rows:
            c.line(px, py + overlap, px + printable[0], py + overlap)
        c.setDash()
        c.setFillColorRGB(0, 0, 0)
        c.setFont("Helvetica-Bold", 5)
        label = f"{_row_name(r)}{col + 1}"
        c.drawString(px, margin + 2, f"Page {label}  ({number} of {n_pages + 1})")
        c.setFont("Helvetica", 3)
        c.drawRightString(
            px + printable[0],
            margin + 2,
            f"row {_row_name(r)} of {_row_name(rows - 1)}, column {col + 1} of {cols}; print at 100 %",
        )
        c.showPage()
    c.save()
    return buf.getvalue()


def png_preview(drawings: list[PieceDrawing], dpi: float = 10.0) -> bytes:
    """A PNG picture of the whole pattern (``dpi`` dots per inch of pattern; 10 gives about 0.4 px/mm)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    if not drawings:
        raise ExportError("the pattern has no pieces to export")
    offsets = layout(drawings)
    lo = np.min([d.bbox[0] + o for d, o in zip(drawings, offsets, strict=True)], axis=0) - 20
    hi = np.max([d.bbox[1] + o for d, o in zip(drawings, offsets, strict=True)], axis=0) + 20
    size_in = (hi - lo) / 25.4
    scale = min(1.0, 16.0 / max(size_in))  # keep the picture at most about 16 x 16 in at this dpi
    fig = Figure(figsize=tuple(size_in * scale), dpi=max(dpi, 72.0))
    ax = fig.add_axes((0, 0, 1, 1))
    for d, o in zip(drawings, offsets, strict=True):
        cut = np.vstack([d.cut, d.cut[:1]]) + o
        sew = np.vstack([d.sew, d.sew[:1]]) + o
        ax.fill(cut[:, 0], cut[:, 1], color="#f3e3e6", lw=0)
        ax.plot(cut[:, 0], cut[:, 1], "k-", lw=0.8)
        for x in d.slashes:
            ax.plot(x[:, 0] + o[0], x[:, 1] + o[1], "k-", lw=0.8)
        ax.plot(sew[:, 0], sew[:, 1], "--", color="#1f5fbf", lw=0.6)
        for n in d.notches:
            for s in n.shapes:
                ax.plot(s[:, 0] + o[0], s[:, 1] + o[1], "-", color="#c02020", lw=0.8)
        g = d.grain + o
        ax.annotate("", xy=g[1], xytext=g[0], arrowprops={"arrowstyle": "->", "color": "#208020", "lw": 0.8})
        for f in d.fold_lines:
            ax.plot(f[:, 0] + o[0], f[:, 1] + o[1], "-.", color="#8020a0", lw=0.8)
        for x in d.internal_lines:
            ax.plot(x[:, 0] + o[0], x[:, 1] + o[1], "-", color="#606060", lw=0.6)
        for sew_loop, cut_loop in d.cutouts:
            for loop, style in ((sew_loop, "--"), (cut_loop, "-")):
                if loop is not None:
                    ring = np.vstack([loop, loop[:1]]) + o
                    ax.plot(ring[:, 0], ring[:, 1], style, color="k", lw=0.6)
        if len(d.drill_holes):
            ax.plot(d.drill_holes[:, 0] + o[0], d.drill_holes[:, 1] + o[1], "o", mfc="none", color="#c02020", ms=3)
        lp = d.label_point + o
        # Small type on a narrow piece, so the name stays on it (a character is about 0.6
        # of the type size wide; 1 mm of pattern is 72 * scale / 25.4 points here).
        width_pt = float(d.bbox[1][0] - d.bbox[0][0]) * 72.0 * scale / 25.4
        size = float(np.clip(0.9 * width_pt / (0.6 * max(len(d.piece.name), 1)), 3.0, 7.0))
        ax.text(lp[0], lp[1], f"{d.piece.name}\nx{d.piece.quantity}", ha="center", va="center", fontsize=size)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.axis("off")
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=max(dpi, 72.0))
    return buf.getvalue()

"""Draw sewing patterns flat: an SVG sheet, a PNG sheet (Pillow), and contact sheets of thumbnails.

One layout serves every renderer: :func:`layout_sheet` packs the panels' bounding boxes into rows
(shelf packing, ``pattern.ordered_panel_names()`` order) on a sheet in cm with y pointing down, and
precomputes every edge, label and name position there. A :class:`SheetFrame` maps sheet cm to
pixels; the SVG and PNG writers only paint. Stitches are shown by matching colours: both edges of a
stitch get one palette colour, chosen by :func:`stitch_colours` so that stitches meeting on a panel
differ; free edges are black.

Drawing is bounded: a pattern past the count, number and curvature limits of validation is a
:class:`PatternError` (:func:`dresscode.pattern.validate.check_limits` with ``DRAW_LIMITS``: a drawing
scales to its pixel budget, so its size limits are far wider than a garment's, and an implausible
pattern, such as an early model's sample that validation rejects, can still be looked at), a sheet never has more than ``MAX_SHEET_PIXELS``
(a larger one is drawn at the scale that fits), the outline that places names and labels has at
most ``OUTLINE_POINTS`` points (plus two per edge), and every text the SVG holds is escaped, with
the characters XML cannot hold (NUL, other control characters, lone surrogates) replaced by U+FFFD.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, replace
from functools import lru_cache
from pathlib import Path
from xml.sax.saxutils import escape, quoteattr

import numpy as np

from dresscode.data.atomic import atomic_write_text, atomic_write_with
from dresscode.errors import PatternError
from dresscode.pattern import geometry as geo
from dresscode.pattern.core import Pattern
from dresscode.pattern.validate import DEFAULT_VALIDATION, check_limits

MAX_SHEET_PIXELS = 1 << 24  # width x height of one drawing, px (16.8 MP: 50 MB of RGB; the PNG is painted at
                            # supersample^2 that size). Real garments take 2 MP at 5 px/cm
DRAW_LIMITS = replace(DEFAULT_VALIDATION, max_panel_extent_cm=1e6, max_coordinate_cm=1e6)  # 10 km: the cost
                                                  # of a drawing does not grow with the garment's size
OUTLINE_POINTS = 4096  # points (plus two per edge) of the outline that places a panel's name and labels:
                       # every panel of a real garment has fewer at the 1.5 cm spacing they are placed with
_NOT_XML = re.compile("[^\t\n\r\x20-\ud7ff\ue000-\ufffd\U00010000-\U0010ffff]")  # outside XML 1.0's Char

# Qualitative palette for stitches: saturated, dark enough to read on the light fill, no greys
# (free edges are black). Ordered so that consecutive entries differ strongly in hue.
STITCH_PALETTE: tuple[str, ...] = (
    "#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#17becf", "#e377c2", "#8c564b",
    "#bcbd22", "#0b3d91", "#a61c3c", "#1b7837", "#c55a00", "#5e3c99", "#00838f", "#c2185b",
    "#e6ab02", "#6aa84f", "#3d85c6", "#e06666",
)
_FREE = "#000000"  # free (unstitched) edges
_CORNER = "#222222"  # vertex dots


@dataclass(frozen=True)
class SheetStyle:
    """How a pattern sheet looks. Sizes on the sheet are in cm and scale with the drawing."""

    gap_cm: float = 8.0  # space between packed panel boxes
    margin_cm: float = 5.0  # empty border around the packed panels
    aspect: float = 1.5  # preferred width / height of the packed sheet (landscape)
    fill: str = "#f3eee3"  # panel fill (muslin)
    background: str = "#ffffff"
    grid_cm: float | None = 10.0  # faint background grid spacing, None for none
    grid_colour: str = "#e9edf2"
    free_width_cm: float = 0.3  # stroke of free (unstitched) edges
    stitch_width_cm: float = 0.8  # stroke of stitched edges
    min_stroke_px: float = 1.0  # strokes never get thinner than this
    max_stroke_px: float = 6.0  # ... nor thicker than this
    vertex_radius_cm: float = 0.4  # corner dots
    name_font_cm: float = 3.2  # panel name size
    edge_font_cm: float = 2.4  # edge-index label size
    min_font_px: float = 6.5  # text smaller than this is left out (thumbnails)
    header: bool = True  # caption line: name, counts, 10 cm scale bar
    header_px: int = 52  # height of the caption strip, px
    edge_labels: bool = True
    panel_names: bool = True
    curve_samples: int = 20  # polyline points per curved edge (PNG)
    supersample: int = 2  # PNG: render at this factor, then downsample (anti-aliasing)


# --- stitch colours -------------------------------------------------------------------------------

def stitch_colours(pattern: Pattern, palette: tuple[str, ...] = STITCH_PALETTE) -> list[str]:
    """One palette colour per stitch (hex strings, stitch order).

    Greedy colouring: each stitch takes the colour with the least conflict with stitches coloured
    before it, where a stitch whose edge is next to ours on a panel loop costs 16, one that shares a
    panel with ours costs 2 per shared panel, and any reuse costs 0.05 (spreads the palette).
    """
    neighbour_of: dict[tuple[str, int], list[int]] = {}  # (panel, edge) -> stitches ending there
    for i, s in enumerate(pattern.stitches):
        for ref in s.refs:
            count = pattern.panel(ref.panel).edge_count  # PatternError for an unknown panel
            if not 0 <= ref.edge < count:
                raise PatternError(f"stitch {i}: no edge {ref.edge} (the panel has {count})", kind="bad_stitch",
                                   source=pattern.source, panel=ref.panel)
            neighbour_of.setdefault((ref.panel, ref.edge), []).append(i)
    by_panel: dict[str, list[int]] = {}
    for i, s in enumerate(pattern.stitches):
        for name in {s.a.panel, s.b.panel}:
            by_panel.setdefault(name, []).append(i)

    chosen: list[int] = []
    usage = np.zeros(len(palette))
    for i, s in enumerate(pattern.stitches):
        cost = 0.05 * usage
        for name in {s.a.panel, s.b.panel}:
            for j in by_panel[name]:
                if j < i:
                    cost[chosen[j]] += 2.0
        for ref in s.refs:
            count = pattern.panels[ref.panel].edge_count
            for k in ((ref.edge - 1) % count, (ref.edge + 1) % count):
                for j in neighbour_of.get((ref.panel, k), ()):
                    if j < i:
                        cost[chosen[j]] += 16.0
        chosen.append(int(np.argmin(cost)))
        usage[chosen[-1]] += 1
    return [palette[c] for c in chosen]


def darken(colour: str, amount: float = 0.3) -> str:
    """``#rrggbb`` mixed with ``amount`` black (edge labels: readable text in the stitch's hue)."""
    rgb = [int(colour[k:k + 2], 16) for k in (1, 3, 5)]
    return "#" + "".join(f"{round(c * (1 - amount)):02x}" for c in rgb)


# --- layout (sheet cm, y down) --------------------------------------------------------------------

@dataclass(frozen=True)
class PlacedPanel:
    """One panel's drawing on the sheet: every array in sheet cm, y pointing down."""

    name: str
    starts: np.ndarray  # (n_edges, 2) edge start points
    ends: np.ndarray  # (n_edges, 2)
    controls: np.ndarray  # (n_edges, 2) absolute quadratic control points (NaN for straight edges)
    outline: np.ndarray  # (m, 2) closed polyline of the curved outline, first point not repeated
    bbox: tuple[float, float, float, float]  # x0, y0, x1, y1
    name_at: np.ndarray  # (2,) centre of the panel name
    name_font_cm: float  # shrunk below the style's size when the panel is too narrow
    edge_label_at: np.ndarray  # (n_edges, 2) centres of the edge-index labels
    edge_label_shown: np.ndarray  # (n_edges,) bool: labels that fit without overlapping

    def edge_polyline(self, index: int, samples: int) -> np.ndarray:
        """(samples, 2) points along edge ``index`` (2 points for a straight edge)."""
        p0, c, p1 = self.starts[index], self.controls[index], self.ends[index]
        if np.isnan(c[0]):
            return np.stack([p0, p1])
        return geo.quadratic_points(p0, c, p1, np.linspace(0.0, 1.0, samples))


@dataclass(frozen=True)
class SheetLayout:
    """Packed panels of one pattern; ``size_cm`` includes the margins."""

    pattern_name: str
    panels: tuple[PlacedPanel, ...]  # pattern.ordered_panel_names() order
    size_cm: tuple[float, float]  # width, height
    stitch_of: dict[tuple[str, int], int]  # (panel, edge) -> index of its stitch (the first, if several)
    stitch_colour: dict[tuple[str, int], str]  # (panel, edge) -> colour of that stitch
    stitch_count: int


def _label_colour(layout: SheetLayout, panel: str, edge: int) -> str:
    colour = layout.stitch_colour.get((panel, edge))
    return "#666666" if colour is None else darken(colour)


def layout_sheet(pattern: Pattern, style: SheetStyle = SheetStyle()) -> SheetLayout:
    """Lay the panels of ``pattern`` out flat, without overlaps, and place all labels."""
    names = pattern.ordered_panel_names()
    if not names:
        raise PatternError("nothing to draw: no panels", kind="empty_pattern", source=pattern.source)
    check_limits(pattern, DRAW_LIMITS)
    local = [_edge_arrays(pattern.panel(n)) for n in names]  # (starts, controls, ends) in panel cm, y up
    outlines = [_sample_edges(*edges, _curve_counts(edges[1], style.curve_samples - 1)) for edges in local]
    lo = np.array([o.min(0) for o in outlines])  # (n, 2)
    hi = np.array([o.max(0) for o in outlines])
    offsets, _ = _pack(hi - lo, style)
    colours = stitch_colours(pattern)
    stitch_of = {(r.panel, r.edge): i for r, i in pattern.stitched_refs().items()}
    stitch_colour = {key: colours[i] for key, i in stitch_of.items()}

    placed = []
    for name, edges, outline, low, high, offset in zip(names, local, outlines, lo, hi, offsets):
        shift = offset + style.margin_cm + np.array([-low[0], high[1]])

        def to_sheet(p, shift=shift):  # panel (x, y up) -> sheet (x right, y down), in its packed slot
            return p * np.array([1.0, -1.0]) + shift
        placed.append(_place_panel(name, *(to_sheet(e) for e in edges), to_sheet(outline), style))
    x1 = max(p.bbox[2] for p in placed) + style.margin_cm
    y1 = max(p.bbox[3] for p in placed) + style.margin_cm
    return SheetLayout(pattern.name, tuple(placed), (float(x1), float(y1)), stitch_of, stitch_colour,
                       len(pattern.stitches))


def _edge_arrays(panel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(starts, controls, ends), each (n_edges, 2) panel cm; controls absolute, NaN for straight edges."""
    v = panel.vertex_array
    starts = v[[e.start for e in panel.edges]]
    ends = v[[e.end for e in panel.edges]]
    relative = np.array([e.curvature if e.curvature is not None else (np.nan, np.nan) for e in panel.edges],
                        dtype=np.float64).reshape(-1, 2)
    return starts, geo.control_to_absolute(starts, ends, relative), ends


def _curve_counts(controls: np.ndarray, curved: int, straight: int = 1) -> np.ndarray:
    return np.where(np.isnan(controls[:, 0]), straight, curved)


def _sample_edges(starts: np.ndarray, controls: np.ndarray, ends: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Closed polyline (sum(counts), 2): ``counts[i]`` points of edge i at t = k / counts[i], k < counts[i].

    A straight edge is the quadratic with its control at the chord midpoint (uniform in t).
    """
    counts = np.asarray(counts, dtype=np.int64)
    edge = np.repeat(np.arange(len(counts)), counts)
    first = np.repeat(np.cumsum(counts) - counts, counts)
    t = ((np.arange(counts.sum()) - first) / np.repeat(counts, counts))[:, None]
    c = np.where(np.isnan(controls), 0.5 * (starts + ends), controls)
    return (1 - t) ** 2 * starts[edge] + 2 * (1 - t) * t * c[edge] + t**2 * ends[edge]


def _shelf(sizes: np.ndarray, row_width: float, gap: float) -> tuple[np.ndarray, tuple[float, float]]:
    """Shelf packing in order: boxes go left to right in rows of at most ``row_width``.

    A box that fits under an earlier box of the current row (no wider than that box's column, no
    taller than the room left above the row's bottom) stacks there instead of opening a column.
    Returns the (n, 2) top-left offsets and the packed (width, height).
    """
    offsets = np.zeros((len(sizes), 2))
    y, row_h, columns = 0.0, 0.0, []  # columns of the current row: [x, width, filled height]
    for k, (w, h) in enumerate(sizes):
        column = next((c for c in columns if w <= c[1] and c[2] + gap + h <= row_h), None)
        if column is not None:
            offsets[k] = (column[0], y + column[2] + gap)
            column[2] += gap + h
            continue
        x = columns[-1][0] + columns[-1][1] + gap if columns else 0.0
        if columns and x + w > row_width:
            x, y, row_h, columns = 0.0, y + row_h + gap, 0.0, []
        columns.append([x, w, h])
        offsets[k] = (x, y)
        row_h = max(row_h, h)
    return offsets, (float((offsets[:, 0] + sizes[:, 0]).max()), y + row_h)


def _pack(sizes: np.ndarray, style: SheetStyle) -> tuple[np.ndarray, tuple[float, float]]:
    """:func:`_shelf` with the row width (of 32 tried) that gives the smallest sheet near ``style.aspect``."""
    widest, total = float(sizes[:, 0].max()), float(sizes[:, 0].sum() + style.gap_cm * (len(sizes) - 1))
    best = None
    for row_width in np.linspace(widest, total, 32):
        offsets, (w, h) = _shelf(sizes, float(row_width) + 1e-6, style.gap_cm)
        w, h = w + 2 * style.margin_cm, h + 2 * style.margin_cm
        ratio = (w / h) / style.aspect
        score = w * h * max(ratio, 1.0 / ratio)
        if best is None or score < best[0] - 1e-9:
            best = (score, offsets, (w, h))
    return best[1], best[2]


def _place_panel(name: str, starts, controls, ends, outline, style: SheetStyle) -> PlacedPanel:
    """Name and edge-label positions of one panel already moved onto the sheet."""
    chords = np.linalg.norm(ends - starts, axis=1)
    spacing = max(1.5, float(chords.sum()) / OUTLINE_POINTS)  # cm between points of the fit and clearance outline
    dense = _sample_edges(starts, controls, ends, np.maximum(np.ceil(chords / spacing), 2).astype(int))
    name_at, name_font = _name_position(dense, name, style)
    label_at, shown = _edge_labels(starts, controls, ends, dense, name_at, len(name) * 0.56 * name_font,
                                   name_font, style)
    x0, y0 = outline.min(0)
    x1, y1 = outline.max(0)
    return PlacedPanel(name, starts, ends, controls, outline, (float(x0), float(y0), float(x1), float(y1)),
                       name_at, name_font, label_at, shown)


def _inside(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Even-odd point-in-polygon: points (k, 2), polygon (m, 2) -> (k,) bool (points in chunks of bounded size)."""
    rows = max(geo.PAIR_CHUNK // len(polygon), 1)
    if len(points) > rows:
        return np.concatenate([_inside(points[lo:lo + rows], polygon) for lo in range(0, len(points), rows)])
    a, b = polygon, np.roll(polygon, -1, axis=0)
    py = points[:, None, 1]
    crosses = (a[None, :, 1] > py) != (b[None, :, 1] > py)  # (k, m)
    dy = b[:, 1] - a[:, 1]
    x_at = a[:, 0] + (py - a[:, 1]) * (b[:, 0] - a[:, 0]) / np.where(dy == 0, 1.0, dy)
    return (crosses & (points[:, None, 0] < x_at)).sum(1) % 2 == 1


def _name_position(dense: np.ndarray, name: str, style: SheetStyle) -> tuple[np.ndarray, float]:
    """Where the panel name goes and its font size (cm).

    Candidates are the centroid and a grid of inside points; a candidate's room is the largest
    scale of the name's text box (plus padding) that holds no outline point. The name takes the
    candidate nearest the centroid among those with (nearly) the most room, at that scale, but never
    below 60 % of the style's size (overlapping a seam line beats unreadable text; the halo helps).
    """
    area = geo.signed_area(dense)
    x, y = dense[:, 0], dense[:, 1]
    cross = x * np.roll(y, -1) - np.roll(x, -1) * y
    if abs(area) > 1e-9:
        centroid = np.array([((x + np.roll(x, -1)) * cross).sum(), ((y + np.roll(y, -1)) * cross).sum()]) / (6 * area)
    else:  # a zero-area loop: its point average
        centroid = dense.mean(0)
    lo, hi = dense.min(0), dense.max(0)
    gx, gy = np.meshgrid(np.linspace(lo[0], hi[0], 14)[1:-1], np.linspace(lo[1], hi[1], 14)[1:-1])
    candidates = np.concatenate([centroid[None], np.stack([gx.ravel(), gy.ravel()], 1)])
    candidates = candidates[_inside(candidates, dense)]
    if len(candidates) == 0:  # degenerate sliver
        return centroid, style.name_font_cm * 0.6
    font = style.name_font_cm
    half = np.array([0.28 * font * len(name) + 0.6, 0.5 * font + 0.5])  # text box half size + padding
    room = np.maximum(np.abs(dense[None, :, 0] - candidates[:, None, 0]) / half[0],
                      np.abs(dense[None, :, 1] - candidates[:, None, 1]) / half[1]).min(1)  # (k,) box scale
    room = np.minimum(room, 1.0)
    closeness = np.linalg.norm(candidates - centroid, axis=1)
    best = np.argmin(np.where(room >= 0.95 * room.max(), closeness, np.inf))
    return candidates[best], font * max(float(room[best]), 0.6)


def _edge_labels(starts, controls, ends, dense, name_at, name_w, name_h, style: SheetStyle):
    """Edge-index label centres just inside each edge's midpoint, and which of them fit.

    Longer edges are labelled first; a label is dropped when its box would overlap the outline, the
    panel name or an earlier label.
    """
    chord = ends - starts
    mid = 0.5 * (starts + ends)
    curved = ~np.isnan(controls[:, 0])
    mid[curved] = 0.25 * starts[curved] + 0.5 * controls[curved] + 0.25 * ends[curved]  # B(0.5)
    length = np.maximum(np.linalg.norm(chord, axis=1), 1e-9)
    sign = 1.0 if geo.signed_area(dense) > 0 else -1.0  # interior lies left of the loop when > 0
    inward = sign * np.stack([-chord[:, 1], chord[:, 0]], 1) / length[:, None]  # tangent at t=0.5 is the chord
    font = style.edge_font_cm
    at = mid + inward * (0.5 * style.stitch_width_cm + 0.75 * font)
    half = np.array([0.32 * font * 2 + 0.2, 0.5 * font + 0.1])  # up to two digits
    ok = length > 1.2 * font  # the costlier tests only for edges long enough
    ok[ok] = geo.clear_of_polyline(at[ok], np.concatenate([dense, dense[:1]]), 0.55 * font) & _inside(at[ok], dense)
    centres, halves = np.zeros((len(at) + 1, 2)), np.zeros((len(at) + 1, 2))  # boxes taken: the name, then labels
    centres[0], halves[0], taken = name_at, (0.5 * name_w, 0.5 * name_h), 1
    shown = np.zeros(len(at), dtype=bool)
    for i in np.argsort(-length, kind="stable"):
        if ok[i] and not (np.abs(at[i] - centres[:taken]) < half + halves[:taken]).all(axis=1).any():
            shown[i] = True
            centres[taken], halves[taken], taken = at[i], half, taken + 1
    return at, shown


# --- frames: sheet cm -> pixels -------------------------------------------------------------------

@dataclass(frozen=True)
class SheetFrame:
    """Pixel geometry of one drawing: ``px = origin + cm * px_per_cm``."""

    px_per_cm: float
    origin: tuple[float, float]  # px of sheet point (0, 0)
    size: tuple[int, int]  # image width, height, px
    header_px: int  # caption strip height at the top (0 without caption)

    def to_px(self, points_cm: np.ndarray) -> np.ndarray:
        return np.asarray(points_cm) * self.px_per_cm + np.asarray(self.origin)

    def font_px(self, cm: float) -> float:
        return cm * self.px_per_cm

    def stroke_px(self, cm: float, style: SheetStyle) -> float:
        return float(np.clip(cm * self.px_per_cm, style.min_stroke_px, style.max_stroke_px))


def sheet_frame(layout: SheetLayout, *, px_per_cm: float | None = None, size: tuple[int, int] | None = None,
                style: SheetStyle = SheetStyle()) -> SheetFrame:
    """The frame for a fixed scale (``px_per_cm``, default 5) or one fitted and centred into ``size``.

    A fixed scale that would make more than ``MAX_SHEET_PIXELS`` is lowered until the sheet fits (the
    scale bar follows it); a ``size`` of more pixels than that is a ValueError."""
    header = style.header_px if style.header else 0
    w_cm, h_cm = layout.size_cm
    if size is None:
        scale = 5.0 if px_per_cm is None else float(px_per_cm)
        if not scale > 0:
            raise ValueError(f"px_per_cm must be positive, got {px_per_cm}")
        while math.ceil(w_cm * scale) * (math.ceil(h_cm * scale) + header) > MAX_SHEET_PIXELS:
            scale *= 0.99 * math.sqrt(MAX_SHEET_PIXELS / (math.ceil(w_cm * scale) * (math.ceil(h_cm * scale) + header)))
        return SheetFrame(scale, (0.0, float(header)), (int(math.ceil(w_cm * scale)),
                                                        int(math.ceil(h_cm * scale)) + header), header)
    if px_per_cm is not None:
        raise ValueError("give size or px_per_cm, not both")
    width, height = int(size[0]), int(size[1])
    if width <= 0 or height <= header:
        raise ValueError(f"image size {size} leaves no room for the drawing (caption {header} px)")
    if width * height > MAX_SHEET_PIXELS:
        raise ValueError(f"image size {size} is more than {MAX_SHEET_PIXELS} pixels")
    scale = min(width / w_cm, (height - header) / h_cm)
    origin = ((width - w_cm * scale) / 2, header + (height - header - h_cm * scale) / 2)
    return SheetFrame(scale, origin, (width, height), header)


def _caption(layout: SheetLayout, style: SheetStyle) -> str:
    parts = [f"{len(layout.panels)} panels", f"{layout.stitch_count} stitches (matching colours)"]
    if style.grid_cm:
        parts.append(f"grid {style.grid_cm:g} cm")
    return " \u00b7 ".join(parts)


def _paint_order(layout: SheetLayout, placed: PlacedPanel) -> tuple[list[int], list[tuple[int, str]]]:
    """Drawing order of a panel's edges: (free edge indices, [(stitched edge index, colour)]).

    Free edges go first, then the corner dots, then the stitched edges from the longest to the
    shortest, so that a short seam is not hidden under its neighbours' round caps or the dots.
    """
    length = np.linalg.norm(placed.ends - placed.starts, axis=1)
    colours = [layout.stitch_colour.get((placed.name, i)) for i in range(len(placed.starts))]
    free = [i for i, c in enumerate(colours) if c is None]
    stitched = sorted(((i, c) for i, c in enumerate(colours) if c is not None), key=lambda e: -length[e[0]])
    return free, stitched


# --- SVG ------------------------------------------------------------------------------------------

def _xml_chars(text: str) -> str:
    """``text`` with each character that XML cannot hold replaced by U+FFFD."""
    return _NOT_XML.sub("\ufffd", text)


def _xml(text: str) -> str:
    """``text`` as XML character data (escaped)."""
    return escape(_xml_chars(text))


def _num(x: float) -> str:
    return f"{x:.2f}".rstrip("0").rstrip(".")


def _svg_edge_path(frame: SheetFrame, p0, c, p1) -> str:
    a, b = frame.to_px(p0), frame.to_px(p1)
    if np.isnan(c[0]):
        return f"M{_num(a[0])},{_num(a[1])} L{_num(b[0])},{_num(b[1])}"
    q = frame.to_px(c)
    return f"M{_num(a[0])},{_num(a[1])} Q{_num(q[0])},{_num(q[1])} {_num(b[0])},{_num(b[1])}"


def _svg_panel_path(frame: SheetFrame, placed: PlacedPanel) -> str:
    a = frame.to_px(placed.starts[0])
    parts = [f"M{_num(a[0])},{_num(a[1])}"]
    for c, p1 in zip(placed.controls, placed.ends):
        b = frame.to_px(p1)
        if np.isnan(c[0]):
            parts.append(f"L{_num(b[0])},{_num(b[1])}")
        else:
            q = frame.to_px(c)
            parts.append(f"Q{_num(q[0])},{_num(q[1])} {_num(b[0])},{_num(b[1])}")
    return " ".join(parts) + " Z"


def pattern_to_svg(pattern: Pattern, *, scale_px_per_cm: float = 4.0, style: SheetStyle = SheetStyle()) -> str:
    """A standalone SVG sheet of ``pattern``: packed panels, stitch colours, caption and scale bar.

    Every panel is a ``<g id="panel-NAME">`` holding one ``<path class="panel">`` (the filled outline)
    and one path per edge, ``class="edge free"`` (black) or ``class="edge stitch"`` (its stitch's
    colour, ``data-stitch`` = stitch index), all ``data-edge`` = edge index, with exact ``M .. Q ..``
    quadratic Bezier commands; coordinates are px, y down.
    """
    layout = layout_sheet(pattern, style)
    frame = sheet_frame(layout, px_per_cm=float(scale_px_per_cm), style=style)
    width, height = frame.size
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}px" height="{height}px" '
           f'viewBox="0 0 {width} {height}">',
           f"<title>{_xml(layout.pattern_name)}</title>",
           "<style>text{font-family:Helvetica,Arial,sans-serif}"
           f".halo{{paint-order:stroke;stroke:{style.fill};stroke-linejoin:round}}</style>",
           f'<rect width="{width}" height="{height}" fill="{style.background}"/>']
    out += _svg_grid(layout, frame, style)
    for placed in layout.panels:
        out += _svg_panel(layout, placed, frame, style)
    if style.header:
        out += _svg_header(layout, frame, style)
    out.append("</svg>")
    return "\n".join(out) + "\n"


def _svg_panel(layout: SheetLayout, placed: PlacedPanel, frame: SheetFrame, style: SheetStyle) -> list[str]:
    """One panel's ``<g>``: filled outline, free edges, corner dots, stitched edges, labels."""
    free_w, stitch_w = frame.stroke_px(style.free_width_cm, style), frame.stroke_px(style.stitch_width_cm, style)
    out = [f'<g id={quoteattr(_xml_chars("panel-" + placed.name))}>',
           f'<path class="panel" d="{_svg_panel_path(frame, placed)}" fill="{style.fill}" stroke="none"/>']
    free, stitched = _paint_order(layout, placed)
    for i in free:
        d = _svg_edge_path(frame, placed.starts[i], placed.controls[i], placed.ends[i])
        out.append(f'<path class="edge free" data-edge="{i}" d="{d}" fill="none" stroke="{_FREE}" '
                   f'stroke-width="{_num(free_w)}" stroke-linecap="round"/>')
    r = frame.stroke_px(style.vertex_radius_cm, style)
    for p in frame.to_px(placed.starts):
        out.append(f'<circle class="corner" cx="{_num(p[0])}" cy="{_num(p[1])}" r="{_num(r)}" fill="{_CORNER}"/>')
    for i, colour in stitched:
        d = _svg_edge_path(frame, placed.starts[i], placed.controls[i], placed.ends[i])
        out.append(f'<path class="edge stitch" data-edge="{i}" data-stitch="{layout.stitch_of[(placed.name, i)]}" '
                   f'd="{d}" fill="none" stroke="{colour}" stroke-width="{_num(stitch_w)}" stroke-linecap="round"/>')
    edge_px = frame.font_px(style.edge_font_cm)
    if style.edge_labels and edge_px >= style.min_font_px:
        for i in np.nonzero(placed.edge_label_shown)[0]:
            p = frame.to_px(placed.edge_label_at[i])
            out.append(f'<text class="edge-index halo" x="{_num(p[0])}" y="{_num(p[1])}" '
                       f'font-size="{_num(edge_px)}" stroke-width="{_num(edge_px * 0.25)}" '
                       f'fill="{_label_colour(layout, placed.name, int(i))}" text-anchor="middle" '
                       f'dominant-baseline="central">{i}</text>')
    name_px = frame.font_px(placed.name_font_cm)
    if style.panel_names and name_px >= style.min_font_px:
        p = frame.to_px(placed.name_at)
        out.append(f'<text class="panel-name halo" x="{_num(p[0])}" y="{_num(p[1])}" font-size="{_num(name_px)}" '
                   f'stroke-width="{_num(name_px * 0.24)}" fill="#222222" '
                   f'text-anchor="middle" dominant-baseline="central">{_xml(placed.name)}</text>')
    out.append("</g>")
    return out


def _grid_lines(layout: SheetLayout, style: SheetStyle) -> list[tuple[np.ndarray, np.ndarray]]:
    """Segments of the background grid in sheet cm, inside the margins."""
    if not style.grid_cm:
        return []
    w, h = layout.size_cm
    m = style.margin_cm * 0.5
    xs = np.append(np.arange(m, w - m, style.grid_cm), w - m)  # full squares, the last one partial
    ys = np.append(np.arange(m, h - m, style.grid_cm), h - m)
    lines = [(np.array([x, m]), np.array([x, h - m])) for x in xs]
    lines += [(np.array([m, y]), np.array([w - m, y])) for y in ys]
    return lines


def _svg_grid(layout: SheetLayout, frame: SheetFrame, style: SheetStyle) -> list[str]:
    lines = _grid_lines(layout, style)
    if not lines:
        return []
    d = " ".join(f"M{_num(a[0])},{_num(a[1])} L{_num(b[0])},{_num(b[1])}"
                 for a, b in ((frame.to_px(p), frame.to_px(q)) for p, q in lines))
    return [f'<path class="grid" d="{d}" fill="none" stroke="{style.grid_colour}" stroke-width="1"/>']


def _scale_bar(frame: SheetFrame) -> tuple[float, float, float]:
    """(x0, y, length) px of the 10 cm scale bar at the caption's right end."""
    length = 10.0 * frame.px_per_cm
    return frame.size[0] - 16 - length, 0.5 * frame.header_px + 2, length


def _svg_header(layout: SheetLayout, frame: SheetFrame, style: SheetStyle) -> list[str]:
    out = [f'<g id="legend"><text x="16" y="22" font-size="18" font-weight="bold" fill="#111111">'
           f"{_xml(layout.pattern_name)}</text>",
           f'<text x="16" y="41" font-size="12" fill="#555555">{_xml(_caption(layout, style))}</text>']
    x0, y, length = _scale_bar(frame)
    for k in range(5):  # alternating black / white 2 cm blocks
        fill = "#111111" if k % 2 == 0 else "#ffffff"
        out.append(f'<rect x="{_num(x0 + k * length / 5)}" y="{_num(y)}" width="{_num(length / 5)}" height="6" '
                   f'fill="{fill}" stroke="#111111" stroke-width="1"/>')
    out.append(f'<text x="{_num(x0 + length / 2)}" y="{_num(y - 6)}" font-size="11" fill="#111111" '
               f'text-anchor="middle">10 cm</text>')
    out.append(f'<line x1="0" y1="{frame.header_px - 0.5}" x2="{frame.size[0]}" y2="{frame.header_px - 0.5}" '
               f'stroke="#d0d4da" stroke-width="1"/></g>')
    return out


def save_svg(pattern: Pattern, path: str | os.PathLike, *, scale_px_per_cm: float = 4.0,
             style: SheetStyle = SheetStyle()) -> Path:
    """Write :func:`pattern_to_svg` to ``path`` atomically."""
    return atomic_write_text(path, pattern_to_svg(pattern, scale_px_per_cm=scale_px_per_cm, style=style))


# --- PNG (Pillow) ---------------------------------------------------------------------------------

@lru_cache(maxsize=64)
def _font(size_px: int):
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=max(size_px, 1))
    except TypeError:  # Pillow < 10.1: a fixed bitmap font
        return ImageFont.load_default()


def pattern_to_image(pattern: Pattern, *, size: tuple[int, int] | None = None, px_per_cm: float | None = None,
                     style: SheetStyle = SheetStyle()):
    """The sheet of :func:`pattern_to_svg` as an RGB ``PIL.Image``.

    ``px_per_cm`` fixes the scale (default 5); ``size=(W, H)`` fits the sheet into W x H px instead.
    Shapes are rendered at ``style.supersample`` times the size and box-downsampled (anti-aliasing);
    text is drawn afterwards at full size (FreeType anti-aliases it already, and faster).
    """
    from PIL import Image, ImageDraw

    layout = layout_sheet(pattern, style)
    frame = sheet_frame(layout, px_per_cm=px_per_cm, size=size, style=style)
    s = max(int(style.supersample), 1)
    big = SheetFrame(frame.px_per_cm * s, (frame.origin[0] * s, frame.origin[1] * s),
                     (frame.size[0] * s, frame.size[1] * s), frame.header_px * s)
    image = Image.new("RGB", big.size, style.background)
    draw = ImageDraw.Draw(image)
    for a, b in _grid_lines(layout, style):
        draw.line([tuple(big.to_px(a)), tuple(big.to_px(b))], fill=style.grid_colour, width=s)
    stitch_w = max(int(round(frame.stroke_px(style.stitch_width_cm, style) * s)), 1)
    free_w = max(int(round(frame.stroke_px(style.free_width_cm, style) * s)), 1)
    dot = frame.stroke_px(style.vertex_radius_cm, style) * s
    for placed in layout.panels:
        draw.polygon([tuple(p) for p in big.to_px(placed.outline)], fill=style.fill)
        free, stitched = _paint_order(layout, placed)
        for i in free:
            _draw_edge(draw, big.to_px(placed.edge_polyline(i, style.curve_samples)), free_w, _FREE)
        for p in big.to_px(placed.starts):
            _disc(draw, p, dot, _CORNER)
        for i, colour in stitched:
            _draw_edge(draw, big.to_px(placed.edge_polyline(i, style.curve_samples)), stitch_w, colour)
    if style.header:
        _draw_scale_bar(draw, frame, s)
        draw.text((16 * s, 22 * s), layout.pattern_name, font=_font(18 * s), fill="#111111", anchor="ls",
                  stroke_width=s // 2, stroke_fill="#111111")  # the title, bold by a half-pixel stroke
    image = image.reduce(s) if s > 1 else image
    draw = ImageDraw.Draw(image)
    for placed in layout.panels:
        _draw_panel_text(draw, layout, placed, frame, style)
    if style.header:
        _draw_caption(draw, layout, frame, style)
    return image


def _draw_edge(draw, points: np.ndarray, width: int, colour: str) -> None:
    """A polyline (m, 2) px with round caps."""
    draw.line([tuple(p) for p in points], fill=colour, width=width, joint="curve")
    for p in (points[0], points[-1]):
        _disc(draw, p, width / 2, colour)


def _disc(draw, centre, radius: float, fill: str) -> None:
    draw.ellipse([centre[0] - radius, centre[1] - radius, centre[0] + radius, centre[1] + radius], fill=fill)


def _draw_panel_text(draw, layout: SheetLayout, placed: PlacedPanel, frame: SheetFrame, style: SheetStyle) -> None:
    edge_px = frame.font_px(style.edge_font_cm)
    if style.edge_labels and edge_px >= style.min_font_px:
        font = _font(int(round(edge_px)))
        for i in np.nonzero(placed.edge_label_shown)[0]:
            draw.text(tuple(frame.to_px(placed.edge_label_at[i])), str(i), font=font, anchor="mm",
                      fill=_label_colour(layout, placed.name, int(i)), stroke_width=1, stroke_fill=style.fill)
    name_px = frame.font_px(placed.name_font_cm)
    if style.panel_names and name_px >= style.min_font_px:
        draw.text(tuple(frame.to_px(placed.name_at)), placed.name, font=_font(int(round(name_px))), anchor="mm",
                  fill="#222222", stroke_width=max(int(round(name_px * 0.12)), 1), stroke_fill=style.fill)


def _draw_scale_bar(draw, frame: SheetFrame, s: int) -> None:
    x0, y, length = _scale_bar(frame)
    for k in range(5):  # alternating black / white 2 cm blocks
        fill = "#111111" if k % 2 == 0 else "#ffffff"
        box = [(x0 + k * length / 5) * s, y * s, (x0 + (k + 1) * length / 5) * s, (y + 6) * s]
        draw.rectangle(box, fill=fill, outline="#111111", width=s)
    draw.line([(0, (frame.header_px - 1) * s), (frame.size[0] * s, (frame.header_px - 1) * s)],
              fill="#d0d4da", width=s)


def _draw_caption(draw, layout: SheetLayout, frame: SheetFrame, style: SheetStyle) -> None:
    draw.text((16, 41), _caption(layout, style), font=_font(12), fill="#555555", anchor="ls")
    x0, y, length = _scale_bar(frame)
    draw.text((x0 + length / 2, y - 5), "10 cm", font=_font(11), fill="#111111", anchor="ms")


def save_png(pattern: Pattern, path: str | os.PathLike, *, size: tuple[int, int] | None = None,
             px_per_cm: float | None = None, style: SheetStyle = SheetStyle()) -> Path:
    """Write :func:`pattern_to_image` to ``path`` as PNG, atomically."""
    image = pattern_to_image(pattern, size=size, px_per_cm=px_per_cm, style=style)
    return atomic_write_with(path, lambda tmp: image.save(tmp, format="PNG"))


# --- contact sheets -------------------------------------------------------------------------------

# Thumbnails: shapes and stitch colours only (text that small would be noise), packed near-square.
THUMBNAIL_STYLE = SheetStyle(header=False, edge_labels=False, panel_names=False, grid_cm=None,
                             aspect=1.1, gap_cm=6.0, margin_cm=3.0, min_stroke_px=1.0, max_stroke_px=2.5)


def contact_sheet_image(patterns: list[Pattern], *, columns: int = 4, cell_px: int = 256,
                        titles: list[str] | None = None, style: SheetStyle = THUMBNAIL_STYLE):
    """A grid of thumbnails (``cell_px`` square cells, a title above each) as a ``PIL.Image``."""
    from PIL import Image, ImageDraw

    if not patterns:
        raise ValueError("contact sheet of no patterns")
    if titles is not None and len(titles) != len(patterns):
        raise ValueError(f"{len(titles)} titles for {len(patterns)} patterns")
    if columns < 1 or cell_px < 48:
        raise ValueError(f"columns must be >= 1 and cell_px >= 48, got {columns}, {cell_px}")
    titles = [p.name for p in patterns] if titles is None else list(titles)
    columns = min(columns, len(patterns))
    rows = -(-len(patterns) // columns)
    if columns * cell_px * rows * cell_px > MAX_SHEET_PIXELS:
        raise ValueError(f"a contact sheet of {len(patterns)} patterns in {cell_px} px cells is more than "
                         f"{MAX_SHEET_PIXELS} pixels")
    title_px = max(14, cell_px // 12)
    sheet = Image.new("RGB", (columns * cell_px, rows * cell_px), "#ffffff")
    draw = ImageDraw.Draw(sheet)
    font = _font(int(title_px * 0.8))
    for k, (pattern, title) in enumerate(zip(patterns, titles)):
        x, y = (k % columns) * cell_px, (k // columns) * cell_px
        thumb = pattern_to_image(pattern, size=(cell_px - 8, cell_px - title_px - 8), style=style)
        sheet.paste(thumb, (x + 4, y + title_px + 4))
        text = _fit_text(draw, title, font, cell_px - 8)
        draw.text((x + cell_px / 2, y + title_px * 0.5 + 3), text, font=font, fill="#222222", anchor="mm")
        draw.rectangle([x, y, x + cell_px - 1, y + cell_px - 1], outline="#d0d4da")
    return sheet


def _fit_text(draw, text: str, font, width: float) -> str:
    """``text`` shortened with an ellipsis until it is at most ``width`` px wide."""
    if draw.textlength(text, font=font) <= width:
        return text
    while text and draw.textlength(text + "\u2026", font=font) > width:
        text = text[:-1]
    return text + "\u2026"


def contact_sheet(patterns: list[Pattern], path: str | os.PathLike, *, columns: int = 4, cell_px: int = 256,
                  titles: list[str] | None = None, style: SheetStyle = THUMBNAIL_STYLE) -> Path:
    """Write :func:`contact_sheet_image` to ``path`` as PNG, atomically."""
    image = contact_sheet_image(patterns, columns=columns, cell_px=cell_px, titles=titles, style=style)
    return atomic_write_with(path, lambda tmp: image.save(tmp, format="PNG"))

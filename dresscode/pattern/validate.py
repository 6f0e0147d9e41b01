"""Geometric and topological validation of a parsed :class:`Pattern`.

Structural problems (missing keys, wrong types, NaN, unknown curvature types, stitches to missing
panels or edges) are caught while reading (:mod:`dresscode.pattern.spec`); this module checks what a
well-formed file can still get wrong. Every problem is one :class:`PatternError` whose ``kind`` is
the quarantine reason.

Limits come from real data: gathered seams are legitimate (the 2021 ``skirt_waistband`` template
sews a 66.7 cm edge to a 30 cm one, ratio 2.2), and any edge count up to the size limits is valid
here (GarmentCode's ``dress_pencil`` has a 21-edge panel); the 14-edge limit belongs to the token
format. The size limits (:mod:`dresscode.pattern.tolerances`: counts, coordinate range, panel
extent, angles, curvature) come first, so that every later check, and every step after
validation, works on a bounded pattern; :func:`check_limits` applies them alone (the drawing does).

Every check is linear in the size of the pattern, up to a log factor: repeated vertices are found
with a k-d tree and crossing outlines by a sweep over segment bounding boxes, never with a matrix of
all pairs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dresscode.errors import PatternError
from dresscode.pattern import geometry as geo
from dresscode.pattern import tolerances as tol
from dresscode.pattern.core import EdgeRef, Pattern


@dataclass(frozen=True)
class ValidationConfig:
    """Tolerances of :func:`validate_pattern` (cm unless noted)."""

    loop_gap_cm: float = tol.CLOSING_GAP_CM               # consecutive edges share a vertex index, or end this close
    min_edge_length_cm: float = tol.ZERO_LENGTH_EDGE_CM   # shorter edges count as zero-length
    repeated_vertex_cm: float = tol.REPEATED_VERTEX_CM    # two loop vertices closer than this are the same point
    min_edges: int = 3                                    # a panel is a polygon
    min_area_cm2: float = tol.DEGENERATE_AREA_CM2         # a smaller panel (cm^2) is degenerate
    max_stitch_ratio: float = tol.MAX_STITCH_RATIO        # longer / shorter stitched edge (gathered seams)
    samples_per_edge: int = 10                            # outline resolution of the self-intersection test
    max_curvature: float = tol.MAX_CURVATURE              # |relative control y| beyond this is a broken curve
    max_panels: int = tol.MAX_PANELS                      # panels in a pattern
    max_panel_vertices: int = tol.MAX_PANEL_VERTICES      # vertices of one panel
    max_panel_edges: int = tol.MAX_PANEL_EDGES            # edges of one panel
    max_vertices: int = tol.MAX_VERTICES                  # vertices of all panels
    max_edges: int = tol.MAX_EDGES                        # edges of all panels
    max_stitches: int = tol.MAX_STITCHES                  # stitches of the pattern
    max_panel_extent_cm: float = tol.MAX_PANEL_EXTENT_CM  # width or height of a panel's vertices
    max_coordinate_cm: float = tol.MAX_COORDINATE_CM      # |coordinate| of a vertex (local, placed), translation
    max_rotation_deg: float = tol.MAX_ROTATION_DEG        # |Euler angle|, degrees


DEFAULT_VALIDATION = ValidationConfig()


def validate_pattern(pattern: Pattern, config: ValidationConfig | None = None) -> None:
    """Raise the first :class:`PatternError` found in ``pattern``; return None when it is valid."""
    problems = find_problems(pattern, config, first_only=True)
    if problems:
        raise problems[0]


def find_problems(pattern: Pattern, config: ValidationConfig | None = None, *,
                  first_only: bool = False) -> list[PatternError]:
    """All problems of a pattern (or just the first), each a :class:`PatternError`."""
    cfg = config or DEFAULT_VALIDATION
    src = pattern.source
    out: list[PatternError] = []

    def report(message, kind, panel=None, edge=None) -> bool:
        out.append(PatternError(message, kind=kind, source=src, panel=panel, edge=edge))
        return first_only

    if not pattern.panels:
        report("pattern has no panels", "empty_pattern")
        return out
    problem = _count_problem(pattern, cfg)
    if problem:  # nothing else is looked at in a pattern past the counts
        report(*problem)
        return out
    for name, panel in pattern.panels.items():
        if _check_structure(name, panel, cfg, report):
            return out
    if out:  # geometry needs well-formed loops
        return out
    geom = _geometry(pattern, cfg.samples_per_edge)
    if _check_geometry(geom, cfg, report):
        return out
    _check_stitches(pattern, geom, cfg, report)
    return out[:1] if first_only else out


def check_limits(pattern: Pattern, config: ValidationConfig | None = None) -> None:
    """Raise the first :class:`PatternError` of the size limits alone (counts, non-finite or out-of-range
    numbers and curvatures, panel extent): what a pattern must pass before any step may work on it.
    Linear time."""
    cfg = config or DEFAULT_VALIDATION
    problem = _count_problem(pattern, cfg) or next(
        (p for name, panel in pattern.panels.items() if (p := _size_problem(name, panel, cfg))), None)
    if problem:
        message, kind, *where = problem
        raise PatternError(message, kind=kind, source=pattern.source, **dict(zip(("panel", "edge"), where)))


def self_intersecting(pattern: Pattern, samples_per_edge: int = DEFAULT_VALIDATION.samples_per_edge) -> bool:
    """Whether any panel outline crosses itself (the 2021 generator's redraw test)."""
    return _geometry(pattern, samples_per_edge).first_crossing() is not None


def _count_problem(pattern: Pattern, cfg: ValidationConfig) -> tuple | None:
    """(message, kind) when the pattern has more panels, vertices, edges or stitches than the limits."""
    vertices = sum(len(p.vertices) for p in pattern.panels.values())
    for count, limit, what, kind in ((pattern.panel_count, cfg.max_panels, "panels", "too_many_panels"),
                                     (vertices, cfg.max_vertices, "vertices in all panels", "too_many_vertices"),
                                     (pattern.edge_count(), cfg.max_edges, "edges in all panels", "too_many_edges"),
                                     (len(pattern.stitches), cfg.max_stitches, "stitches", "too_many_stitches")):
        if count > limit:
            return f"{count} {what}: the limit is {limit}", kind
    return None


def _size_problem(name: str, panel, cfg: ValidationConfig) -> tuple | None:
    """(message, kind, panel, edge) of the first size limit a panel breaks: its counts, a non-finite
    number, its extent, a vertex, translation, angle or curvature out of range. O(vertices + edges)."""
    for count, limit, what in ((len(panel.vertices), cfg.max_panel_vertices, "vertices"),
                               (len(panel.edges), cfg.max_panel_edges, "edges")):
        if count > limit:
            return f"{count} {what}: the limit is {limit} per panel", f"too_many_{what}", name
    v = panel.vertex_array
    if not np.isfinite(v).all() or not all(math.isfinite(x) for x in (*panel.translation, *panel.rotation)):
        return "non-finite coordinates", "non_finite", name
    extent = np.ptp(v, axis=0) if len(v) else np.zeros(2)
    if extent.max() > cfg.max_panel_extent_cm:
        return (f"panel is {extent[0]:.4g} x {extent[1]:.4g} cm: the limit is {cfg.max_panel_extent_cm:g} cm across",
                "panel_too_large", name)
    reach = cfg.max_coordinate_cm
    if len(v) and np.abs(v).max() > reach:
        k = int(np.argmax(np.abs(v).max(axis=1)))
        return (f"vertex {k} at ({v[k, 0]:.4g}, {v[k, 1]:.4g}) cm: beyond \u00b1{reach:g} cm", "out_of_range", name,
                _edge_from(panel, k))
    if max(map(abs, panel.translation)) > reach:
        return f"translation {_triple(panel.translation)} cm: beyond \u00b1{reach:g} cm", "out_of_range", name
    if max(map(abs, panel.rotation)) > cfg.max_rotation_deg:
        return (f"rotation {_triple(panel.rotation)} degrees: beyond \u00b1{cfg.max_rotation_deg:g} degrees",
                "out_of_range", name)
    # placed: a rotation keeps lengths, so only a panel this far out can reach past the range
    if len(v) and max(map(abs, panel.translation)) + 2 ** 0.5 * np.abs(v).max() > reach:
        placed = geo.panel_vertices_3d(panel)
        if np.abs(placed).max() > reach:
            k = int(np.argmax(np.abs(placed).max(axis=1)))
            return (f"vertex {k} lies at {_triple(placed[k])} cm once placed: beyond \u00b1{reach:g} cm",
                    "out_of_range", name, _edge_from(panel, k))
    for i, e in enumerate(panel.edges):  # a curve bulges at most max_curvature chord lengths from its edge
        if e.curvature is not None:
            if not all(math.isfinite(c) for c in e.curvature):
                return "non-finite curvature", "non_finite", name, i
            if abs(e.curvature[1]) > cfg.max_curvature or not -cfg.max_curvature <= e.curvature[0] <= 1 + cfg.max_curvature:
                return f"curvature {tuple(round(c, 3) for c in e.curvature)} is out of range", "bad_curvature", name, i
    return None


def _edge_from(panel, vertex: int) -> int | None:
    """The first edge that starts at ``vertex``, None when none does."""
    return next((i for i, e in enumerate(panel.edges) if e.start == vertex), None)


def _triple(values) -> str:
    return "(" + ", ".join(f"{float(x):.4g}" for x in values) + ")"


def _check_structure(name, panel, cfg: ValidationConfig, report) -> bool:
    """Cheap per-panel checks; returns True when the caller should stop (first_only and a problem)."""
    problem = _size_problem(name, panel, cfg)
    if problem:
        return report(*problem)
    v = panel.vertices
    n = len(panel.edges)
    if n < cfg.min_edges:
        return report(f"{n} edges: a panel needs at least {cfg.min_edges}", "too_few_edges", name)
    for i, e in enumerate(panel.edges):
        if not (0 <= e.start < len(v) and 0 <= e.end < len(v)):
            return report(f"endpoint index outside the {len(v)} vertices", "bad_vertex_index", name, i)
    for i, e in enumerate(panel.edges):
        nxt = panel.edges[(i + 1) % n]
        if e.end != nxt.start:
            gap = math.dist(v[e.end], v[nxt.start])
            if gap > cfg.loop_gap_cm:
                return report(f"open loop: ends {gap:.3g} cm from the start of edge {(i + 1) % n}", "open_loop", name, i)
    return False


class _PatternGeometry:
    """All edges of all panels in flat arrays, so that one numpy pass checks the whole pattern.

    Rows are edges in panel order: ``panel`` (E,) panel index, ``edge`` (E,) index in its panel,
    ``lengths`` (E,) cm; the outline ``points`` (P, 2) with ``point_panel`` / ``point_edge`` (P,).
    """

    def __init__(self, pattern: Pattern, samples: int):
        self.names = list(pattern.panels)
        self.index = {n: k for k, n in enumerate(self.names)}
        rows, panel_ids, edge_ids, curved = [], [], [], []
        for k, panel in enumerate(pattern.panels.values()):
            v = panel.vertices
            for i, e in enumerate(panel.edges):
                c = e.curvature if e.curvature is not None else (0.5, 0.0)
                rows.append((*v[e.start], *v[e.end], *c))
                panel_ids.append(k)
                edge_ids.append(i)
                curved.append(e.curvature is not None)
        a = np.asarray(rows, dtype=np.float64)  # (E, 6)
        self.panel = np.asarray(panel_ids)
        self.edge = np.asarray(edge_ids)
        p0, p1, rel = a[:, 0:2], a[:, 2:4], a[:, 4:6]
        control = geo.control_to_absolute(p0, p1, rel)
        self.starts = p0
        self.lengths = geo.quadratic_lengths(p0, control, p1)
        t = np.linspace(0.0, 1.0, samples)[None, :-1, None]  # (1, S-1, 1)
        pts = (1 - t) ** 2 * p0[:, None] + 2 * (1 - t) * t * control[:, None] + t**2 * p1[:, None]
        keep = np.ones(pts.shape[:2], dtype=bool)
        keep[~np.asarray(curved), 1:] = False
        self.points = pts[keep]  # (P, 2), each panel's outline in loop order
        self.point_panel = np.broadcast_to(self.panel[:, None], keep.shape)[keep]
        self.point_edge = np.broadcast_to(self.edge[:, None], keep.shape)[keep]

    def loops(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(first point of each panel, last point of each panel, next point index (P,))."""
        if not hasattr(self, "_loops"):
            first = np.r_[0, np.nonzero(np.diff(self.point_panel))[0] + 1]
            last = np.r_[first[1:], len(self.points)] - 1
            nxt = np.arange(len(self.points)) + 1
            nxt[last] = first
            self._loops = (first, last, nxt)
        return self._loops

    def first_crossing(self) -> tuple[int, int] | None:
        """The first pair (a, b) of outline segments that cross, in point order (cached)."""
        if not hasattr(self, "_crossing"):
            self._crossing = _first_crossing(self)
        return self._crossing

    def edge_length(self, panel_index: int, edge: int) -> float:
        if not hasattr(self, "_row"):
            self._row = {(int(p), int(e)): k for k, (p, e) in enumerate(zip(self.panel, self.edge))}
        return float(self.lengths[self._row[(panel_index, edge)]])


def _geometry(pattern: Pattern, samples: int) -> "_PatternGeometry":
    """The pattern's flat geometry, computed once per (pattern, resolution).

    Patterns are immutable, so the arrays are cached in the instance's ``__dict__`` (as
    ``functools.cached_property`` does; a frozen dataclass only blocks ``__setattr__``): a sampler's
    self-intersection redraw test and the validation that follows share one computation."""
    cache = pattern.__dict__.setdefault("_geometry_cache", {})
    if samples not in cache:
        cache[samples] = _PatternGeometry(pattern, samples)
    return cache[samples]


def _check_geometry(g: "_PatternGeometry", cfg: ValidationConfig, report) -> bool:
    short = np.nonzero(g.lengths < cfg.min_edge_length_cm)[0]
    if len(short):
        k = int(short[0])
        return report(f"zero-length edge ({g.lengths[k]:.3g} cm)", "zero_length_edge", g.names[g.panel[k]],
                      int(g.edge[k]))
    close = geo.first_close_pair(g.starts, g.panel, cfg.repeated_vertex_cm)
    if close:
        i, j, d = close
        return report(f"edges {g.edge[i]} and {g.edge[j]} start at the same point ({d:.3g} cm apart)",
                      "repeated_vertex", g.names[g.panel[j]], int(g.edge[j]))
    # signed area per panel (shoelace over each closed outline); orientation is not checked: real 2021
    # templates have clockwise back panels (the loop direction decides which side faces out)
    pts, pp = g.points, g.point_panel
    first, last, nxt = g.loops()
    areas = geo.loop_areas(pts, pts[nxt], first=first)
    tiny = np.nonzero(np.abs(areas) < cfg.min_area_cm2)[0]
    if len(tiny):
        k = int(tiny[0])
        return report(f"degenerate panel (area {areas[k]:.3g} cm^2)", "degenerate_panel", g.names[pp[first[k]]])
    hit = g.first_crossing()
    if hit:
        a, b = hit
        return report(f"outline crosses itself (edge {g.point_edge[a]} crosses edge {g.point_edge[b]})",
                      "self_intersection", g.names[pp[a]], int(g.point_edge[a]))
    return False


def _first_crossing(g: "_PatternGeometry") -> tuple[int, int] | None:
    """The first crossing of the whole outline; panel by panel for more than 256 points, each with its
    own extent in the tolerance of the orientation test (as it has always been tested there)."""
    pts, pp = g.points, g.point_panel
    first, last, nxt = g.loops()
    if len(pts) <= 256:
        hits = geo.segment_crossings(pts, nxt, pp, first_only=True)
    else:
        hits = np.zeros((0, 2), dtype=np.int64)
        for lo, hi in zip(first, last + 1):
            hits = geo.segment_crossings(pts[lo:hi], nxt[lo:hi] - lo, pp[lo:hi], first_only=True) + lo
            if len(hits):
                break
    return (int(hits[0, 0]), int(hits[0, 1])) if len(hits) else None


def _check_stitches(pattern: Pattern, g: _PatternGeometry, cfg: ValidationConfig, report) -> bool:
    seen: dict[EdgeRef, int] = {}
    for si, s in enumerate(pattern.stitches):
        for ref in s.refs:
            if ref.panel not in pattern.panels:
                return report(f"stitch {si} names a missing panel", "missing_panel", ref.panel)
            if not 0 <= ref.edge < len(pattern.panels[ref.panel].edges):
                return report(f"stitch {si} names a missing edge", "missing_edge", ref.panel, ref.edge)
        if s.a == s.b:
            return report(f"stitch {si} sews an edge to itself", "self_stitch", s.a.panel, s.a.edge)
        for ref in s.refs:
            if ref in seen:
                return report(f"edge is stitched twice (stitches {seen[ref]} and {si})", "double_stitch",
                              ref.panel, ref.edge)
            seen[ref] = si
        la = g.edge_length(g.index[s.a.panel], s.a.edge)
        lb = g.edge_length(g.index[s.b.panel], s.b.edge)
        ratio = geo.length_ratio(la, lb)
        if ratio > cfg.max_stitch_ratio:
            return report(f"stitch {si} sews {la:.1f} cm to {lb:.1f} cm (ratio {ratio:.2f} > "
                          f"{cfg.max_stitch_ratio})", "stitch_length_mismatch", s.a.panel, s.a.edge)
    return False

"""Fit panels into the token format's K edges by merging adjacent edges into one quadratic.

GarmentCode panels can have more than K = 14 edges (``dress_pencil``'s ``skirt_back`` has 21).
Pairs of adjacent edges are merged, cheapest first, while a panel has more than K edges and the
merged quadratic stays within ``tolerance_cm`` of both originals (symmetric Hausdorff distance).
A pair may merge when both edges are free, or when both are stitched to two adjacent edges of one
partner panel, which then merge in the same step (the seam stays 1-to-1). A panel that cannot fit
raises :class:`TokenError` (the garment is quarantined with that reason).

The work is bounded: a pattern with more than ``MAX_SIMPLIFY_MERGES`` edges past K (summed over its
panels) is refused at once ("too many edges to simplify"), so there are at most that many merge
steps, and the cost of merging two edges is computed once per pair of edge shapes (each step changes
only the pairs around its merge).
"""

from __future__ import annotations

import numpy as np

from dresscode.pattern import geometry as geo
from dresscode.pattern import tolerances as tol
from dresscode.pattern.core import Edge, EdgeRef, Panel, Pattern, Stitch
from dresscode.tokens.format import K

_T = np.linspace(0.0, 1.0, 17)
MAX_SIMPLIFY_MERGES = 64  # edges past K, summed over the panels, that may be merged away: real patterns need
                          # at most 16 (GarmentCode's js_mean_all); a 3,000-edge panel merged for minutes


def _edge_polyline(panel: Panel, i: int) -> np.ndarray:
    e = panel.edges[i]
    v = panel.vertex_array
    return geo.edge_curve(v[e.start], v[e.end], e.curvature, len(_T))


def fit_quadratic(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Least-squares quadratic through a polyline (m, 2) with fixed ends -> (control (2,), deviation cm)."""
    p0, p2 = points[0], points[-1]
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    t = np.concatenate([[0.0], np.cumsum(seg)]) / max(seg.sum(), 1e-12)
    b = 2 * t * (1 - t)
    rest = points - (1 - t)[:, None] ** 2 * p0 - (t**2)[:, None] * p2
    c = (b[:, None] * rest).sum(0) / max((b * b).sum(), 1e-12)
    dev = geo.curve_deviation(points, geo.quadratic_points(p0, c, p2, np.linspace(0, 1, 33)))
    return c, dev


def _merge_cost(panel: Panel, i: int, cache: dict) -> tuple[float, np.ndarray]:
    """(deviation cm, control (2,)) of edges i and i+1 merged into one quadratic; ``cache`` holds the costs
    by the shapes of the two edges (a merge leaves the other pairs of a panel as they were)."""
    n = panel.edge_count
    a, b = panel.edges[i], panel.edges[(i + 1) % n]
    v = panel.vertices
    key = (v[a.start], v[a.end], a.curvature, v[b.start], v[b.end], b.curvature)
    if key not in cache:
        pts = np.concatenate([_edge_polyline(panel, i), _edge_polyline(panel, (i + 1) % n)[1:]])
        c, dev = fit_quadratic(pts)
        cache[key] = (dev, c)
    return cache[key]


def _merged_panel(panel: Panel, i: int, control: np.ndarray) -> tuple[Panel, dict[int, int]]:
    """Merge edges i and i+1 (cyclic) of a closed loop; returns the panel and old->new edge indices."""
    n = panel.edge_count
    j = (i + 1) % n
    v = panel.vertex_array
    start, end = v[panel.edges[i].start], v[panel.edges[j].end]
    rel = geo.control_to_relative(start, end, control)
    straight = abs(rel[1]) < tol.MERGED_STRAIGHT_CY
    new_edges, mapping = [], {}
    for k in range(n):
        if k == j:  # edge j goes into edge i (j = 0 comes before i when the pair wraps around the loop)
            continue
        e = panel.edges[k]
        if k == i:
            e = Edge(e.start, panel.edges[j].end, None if straight else (float(rel[0]), float(rel[1])))
        mapping[k] = len(new_edges)
        new_edges.append(e)
    mapping[j] = mapping[i]
    return panel.with_(edges=tuple(new_edges)), mapping


def _partner_pair(pattern: Pattern, name: str, i: int, stitch_of: dict) -> tuple[str, int] | None:
    """For stitched edges i, i+1 of panel ``name``: the partner panel and the first of its two adjacent
    edges they are sewn to, or None when the pair cannot merge as a seam."""
    n = pattern.panels[name].edge_count
    a, b = EdgeRef(name, i), EdgeRef(name, (i + 1) % n)
    pa, pb = stitch_of.get(a), stitch_of.get(b)
    if pa is None or pb is None or pa.panel != pb.panel or pa.panel == name:
        return None
    m = pattern.panels[pa.panel].edge_count
    if (pb.edge + 1) % m == pa.edge:  # seams run in opposite directions: partner order is reversed
        return pa.panel, pb.edge
    if (pa.edge + 1) % m == pb.edge:
        return pa.panel, pa.edge
    return None


def fit_to_k(pattern: Pattern, *, tolerance_cm: float = tol.SIMPLIFY_TOLERANCE_CM, k: int = K) -> tuple[Pattern, int]:
    """Merge edges until every panel has at most ``k`` (see module doc); returns (pattern, merges)."""
    from dresscode.tokens.codec import TokenError

    excess = sum(max(p.edge_count - k, 0) for p in pattern.panels.values())
    if excess > MAX_SIMPLIFY_MERGES:
        worst = max(pattern.panels, key=lambda n: pattern.panels[n].edge_count)
        raise TokenError(f"{pattern.name}: too many edges to simplify: panel '{worst}' has "
                         f"{pattern.panels[worst].edge_count} edges, and all panels {excess} past the {k} of the "
                         f"format (the limit is {MAX_SIMPLIFY_MERGES})")
    merges, costs = 0, {}
    while True:
        over = [n for n, p in pattern.panels.items() if p.edge_count > k]
        if not over:
            return pattern, merges
        stitch_of: dict[EdgeRef, EdgeRef] = {}
        for s in pattern.stitches:
            stitch_of[s.a], stitch_of[s.b] = s.b, s.a
        best = None
        for name in over:
            panel = pattern.panels[name]
            for i in range(panel.edge_count):
                a, b = EdgeRef(name, i), EdgeRef(name, (i + 1) % panel.edge_count)
                partner = None
                if a in stitch_of or b in stitch_of:
                    partner = _partner_pair(pattern, name, i, stitch_of)
                    if partner is None:
                        continue
                cost, control = _merge_cost(panel, i, costs)
                if partner is not None:
                    pcost, pcontrol = _merge_cost(pattern.panels[partner[0]], partner[1], costs)
                    cost = max(cost, pcost)
                else:
                    pcontrol = None
                if cost <= tolerance_cm and (best is None or cost < best[0]):
                    best = (cost, name, i, control, partner, pcontrol)
        if best is None:
            worst = max(over, key=lambda n: pattern.panels[n].edge_count)
            raise TokenError(f"{pattern.name}: panel '{worst}' has {pattern.panels[worst].edge_count} edges and "
                             f"cannot be simplified to {k} within {tolerance_cm} cm")
        _, name, i, control, partner, pcontrol = best
        pattern = _apply_merge(pattern, name, i, control)
        if partner is not None:
            pattern = _apply_merge(pattern, partner[0], partner[1], pcontrol)
        merges += 1


def _apply_merge(pattern: Pattern, name: str, i: int, control: np.ndarray) -> Pattern:
    panel, mapping = _merged_panel(pattern.panels[name], i, control)
    panels = dict(pattern.panels)
    panels[name] = panel
    stitches, seen = [], set()
    for s in pattern.stitches:
        refs = tuple(EdgeRef(r.panel, mapping[r.edge]) if r.panel == name else r for r in s.refs)
        key = tuple(sorted(refs))
        if key in seen:  # the two halves of a merged seam collapse into one stitch
            continue
        seen.add(key)
        stitches.append(Stitch(refs[0], refs[1], s.right_wrong))
    return pattern.with_(panels=panels, stitches=tuple(stitches))

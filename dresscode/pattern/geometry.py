"""Pattern geometry as pure array functions (cm units).

Conventions: 2D points are ``(2,)`` or ``(n, 2)`` float64; relative control points use the 2021
spec's frame (x along the edge, y along the edge rotated 90 degrees counter-clockwise, both as a
fraction of the edge's chord length). 3D placement is ``world = R @ (x, y, 0) + translation`` with
``R = Rz @ Ry @ Rx`` from XYZ Euler degrees.
"""

from __future__ import annotations

import numpy as np

from dresscode.pattern import tolerances as tol

# Gauss-Legendre nodes on [0, 1] for curve lengths (exact enough for quadratics: error < 1e-9 cm).
_GL_X, _GL_W = np.polynomial.legendre.leggauss(16)
_GL_T = 0.5 * (_GL_X + 1.0)
_GL_W = 0.5 * _GL_W
PAIR_CHUNK = 1 << 16  # pairs (segment-segment, point-segment) tested at once: bounds the working memory


# --- edge frames and Bezier evaluation -----------------------------------------------------------

def control_to_absolute(start: np.ndarray, end: np.ndarray, relative: np.ndarray) -> np.ndarray:
    """Relative control points -> absolute ones, each in the frame of its edge start -> end.

    start, end, relative: (..., 2) float, one edge (2,) or n edges (n, 2) -> (..., 2):
    ``start + rx * chord + ry * perp`` with ``chord = end - start`` and ``perp`` the chord turned 90
    degrees counter-clockwise. A straight edge written as a quadratic has relative (0.5, 0).
    """
    chord = end - start
    perp = np.stack([-chord[..., 1], chord[..., 0]], axis=-1)
    return start + relative[..., :1] * chord + relative[..., 1:] * perp


def control_to_relative(start: np.ndarray, end: np.ndarray, absolute: np.ndarray) -> np.ndarray:
    """Absolute control point (2,) -> relative (2,) for one edge. Inverse of :func:`control_to_absolute`."""
    chord = end - start
    perp = np.array([-chord[1], chord[0]])
    denom = float(chord @ chord)
    offset = absolute - start
    return np.array([offset @ chord / denom, offset @ perp / denom])


def quadratic_points(p0: np.ndarray, c: np.ndarray, p1: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Quadratic Bezier at parameters t (m,) -> (m, 2)."""
    t = np.asarray(t, dtype=np.float64)[:, None]
    return (1 - t) ** 2 * p0 + 2 * (1 - t) * t * c + t**2 * p1


def quadratic_derivative(p0: np.ndarray, c: np.ndarray, p1: np.ndarray, t: np.ndarray) -> np.ndarray:
    """d/dt of the quadratic Bezier at t (m,) -> (m, 2)."""
    t = np.asarray(t, dtype=np.float64)[:, None]
    return 2 * (1 - t) * (c - p0) + 2 * t * (p1 - c)


def cubic_points(p0: np.ndarray, c1: np.ndarray, c2: np.ndarray, p1: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Cubic Bezier at parameters t (m,) -> (m, 2)."""
    t = np.asarray(t, dtype=np.float64)[:, None]
    s = 1 - t
    return s**3 * p0 + 3 * s**2 * t * c1 + 3 * s * t**2 * c2 + t**3 * p1


def split_quadratic(p0: np.ndarray, c: np.ndarray, p1: np.ndarray, t: float):
    """De Casteljau split at t -> ((p0, c_a, m), (m, c_b, p1)); exact."""
    a = p0 + t * (c - p0)
    b = c + t * (p1 - c)
    m = a + t * (b - a)
    return (p0, a, m), (m, b, p1)


def split_cubic(p0, c1, c2, p1, t: float = 0.5):
    """De Casteljau split of a cubic at t -> two cubics (each a 4-tuple of (2,) points)."""
    a, b, c = p0 + t * (c1 - p0), c1 + t * (c2 - c1), c2 + t * (p1 - c2)
    d, e = a + t * (b - a), b + t * (c - b)
    m = d + t * (e - d)
    return (p0, a, d, m), (m, e, c, p1)


def quadratic_length(p0: np.ndarray, c: np.ndarray, p1: np.ndarray) -> float:
    """Arc length of a quadratic Bezier (Gauss-Legendre, 16 nodes)."""
    speed = np.linalg.norm(quadratic_derivative(p0, c, p1, _GL_T), axis=1)
    return float(speed @ _GL_W)


def quadratic_t_at_length_fraction(p0, c, p1, fraction: float, samples: int = 257) -> float:
    """Parameter t at which the arc length from p0 is ``fraction`` of the whole."""
    t = np.linspace(0.0, 1.0, samples)
    pts = quadratic_points(p0, c, p1, t)
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    return float(np.interp(fraction * cum[-1], cum, t))


def polyline_distance(points: np.ndarray, polyline: np.ndarray) -> np.ndarray:
    """Distance of each point (m, 2) to a polyline (k, 2) -> (m,).

    The points go in chunks of at most ``PAIR_CHUNK`` point-segment pairs: memory O(m + k + chunk)."""
    a, b = polyline[:-1], polyline[1:]  # (k-1, 2)
    ab = b - a
    denom = np.maximum((ab * ab).sum(1), 1e-30)
    rows = max(PAIR_CHUNK // max(len(a), 1), 1)
    out = []
    for lo in range(0, max(len(points), 1), rows):
        p = points[lo:lo + rows]
        ap = p[:, None, :] - a[None]  # (rows, k-1, 2)
        u = np.clip((ap * ab[None]).sum(-1) / denom[None], 0.0, 1.0)
        closest = a[None] + u[..., None] * ab[None]
        out.append(np.linalg.norm(p[:, None, :] - closest, axis=-1).min(axis=1))
    return np.concatenate(out)


def clear_of_polyline(points: np.ndarray, polyline: np.ndarray, distance: float) -> np.ndarray:
    """(m,) bool: whether each point (m, 2) lies farther than ``distance`` from a polyline (k, 2).

    The decision ``polyline_distance(points, polyline) > distance``, with the same arithmetic on the
    pairs that can decide it: a segment within ``distance`` of a point has its midpoint within
    ``distance`` plus half the longest segment, so a k-d tree of the midpoints picks them
    (O((m + k) log k), not O(m k))."""
    from scipy.spatial import cKDTree

    a, b = polyline[:-1], polyline[1:]  # (k-1, 2)
    if not len(points) or not len(a):
        return np.ones(len(points), dtype=bool)
    ab = b - a
    denom = np.maximum((ab * ab).sum(1), 1e-30)
    reach = distance + 0.5 * float(np.sqrt(denom.max()))
    near = cKDTree(0.5 * (a + b)).query_ball_point(points, reach * (1 + 1e-9))
    counts = np.array([len(n) for n in near], dtype=np.int64)
    p = np.repeat(np.arange(len(points)), counts)  # (pairs,) point of each candidate pair ...
    s = np.fromiter((j for n in near for j in n), dtype=np.int64, count=int(counts.sum()))  # ... and segment
    ap = points[p] - a[s]
    u = np.clip((ap * ab[s]).sum(-1) / denom[s], 0.0, 1.0)
    d = np.linalg.norm(points[p] - (a[s] + u[..., None] * ab[s]), axis=-1)
    nearest = np.full(len(points), np.inf)
    np.minimum.at(nearest, p, d)
    return nearest > distance


def curve_deviation(curve_a: np.ndarray, curve_b: np.ndarray) -> float:
    """Symmetric Hausdorff distance between two densely sampled curves (m, 2), (k, 2)."""
    return float(max(polyline_distance(curve_a, curve_b).max(), polyline_distance(curve_b, curve_a).max()))


# --- conversions of GarmentCode curve types to quadratic segments ---------------------------------

_DENSE = np.linspace(0.0, 1.0, 65)


def cubic_to_quadratics(p0, c1, c2, p1, *, tolerance: float, max_depth: int = 6):
    """Approximate a cubic Bezier by quadratic segments within ``tolerance`` (cm).

    Returns (segments, max_deviation): segments is a list of (p0, c, p1) absolute points; a cubic
    is split at t = 0.5 until each piece's best single quadratic (control at
    (3 (c1 + c2) - (p0 + p1)) / 4, exact when the cubic is a degree-raised quadratic) fits.
    """
    pieces = [(np.asarray(p0, float), np.asarray(c1, float), np.asarray(c2, float), np.asarray(p1, float))]
    for _depth in range(max_depth + 1):
        out, worst, ok = [], 0.0, True
        for q0, q1, q2, q3 in pieces:
            c = (3 * (q1 + q2) - (q0 + q3)) / 4
            dev = curve_deviation(cubic_points(q0, q1, q2, q3, _DENSE), quadratic_points(q0, c, q3, _DENSE))
            worst = max(worst, dev)
            ok &= dev <= tolerance
            out.append((q0, c, q3))
        if ok or _depth == max_depth:
            return out, worst
        pieces = [half for piece in pieces for half in split_cubic(*piece)]
    raise AssertionError("unreachable")


def circle_through(p0: np.ndarray, pm: np.ndarray, p1: np.ndarray) -> tuple[np.ndarray, float]:
    """Centre (2,) and radius of the circle through three points."""
    ax, ay = p0
    bx, by = pm
    cx, cy = p1
    d = 2 * (ax * (by - cy) + bx * (cy - ay) + cx * (ay - by))
    if abs(d) < tol.COLLINEAR_CM2:
        raise ValueError("collinear points")
    a2, b2, c2 = ax * ax + ay * ay, bx * bx + by * by, cx * cx + cy * cy
    ux = (a2 * (by - cy) + b2 * (cy - ay) + c2 * (ay - by)) / d
    uy = (a2 * (cx - bx) + b2 * (ax - cx) + c2 * (bx - ax)) / d
    centre = np.array([ux, uy])
    return centre, float(np.linalg.norm(p0 - centre))


def circle_relative_height(chord: float, radius: float, large_arc: bool, right: bool) -> float:
    """GarmentCode circle params -> relative y of the arc's midpoint (x = 0.5).

    The arc's midpoint sits at distance r -+ sqrt(r^2 - d^2/4) from the chord (+ for the large arc),
    on the right of the edge direction when ``right`` (negative relative y).
    """
    centre_offset = np.sqrt(max(radius**2 - chord**2 / 4, 0.0))
    height = radius + centre_offset if large_arc else radius - centre_offset
    return float(-height / chord if right else height / chord)


def arc_to_quadratics(p0, pm, p1, *, tolerance: float, max_segments: int = 64):
    """Approximate the circular arc p0 -> pm -> p1 by the fewest segments of :func:`arc_segments`
    (at most ``max_segments``) within ``tolerance``.

    A count whose first segment already strays farther than ``tolerance`` from the arc is passed over
    without measuring the others (the deviation is at least that far): an arc that needs many
    segments costs one short measurement per count tried. Returns (segments, max_deviation) like
    :func:`cubic_to_quadratics`.
    """
    for count in range(1, max_segments + 1):
        arc, segs, pts = _arc_pieces(p0, pm, p1, count)
        if count < max_segments and polyline_distance(pts[0], arc).max() > tolerance:
            continue
        dev = curve_deviation(arc, np.concatenate(pts))
        if dev <= tolerance or count == max_segments:
            return segs, dev
    raise AssertionError("unreachable")


def arc_segments(p0, pm, p1, count: int):
    """The circular arc p0 -> pm -> p1 as ``count`` quadratic segments of equal angle.

    Each segment's control point is the intersection of the arc tangents at its ends.
    Returns (segments as (p0, c, p1) absolute points, max deviation from the arc in cm).
    """
    arc, segs, pts = _arc_pieces(p0, pm, p1, count)
    return segs, curve_deviation(arc, np.concatenate(pts))


def _arc_pieces(p0, pm, p1, count: int):
    """(the arc sampled (65, 2), its ``count`` segments, each segment sampled (65, 2))."""
    p0, pm, p1 = (np.asarray(p, float) for p in (p0, pm, p1))
    centre, radius = circle_through(p0, pm, p1)
    a0 = np.arctan2(*(p0 - centre)[::-1])
    am = np.arctan2(*(pm - centre)[::-1])
    a1 = np.arctan2(*(p1 - centre)[::-1])
    # sweep from a0 to a1 passing through am
    ccw = (am - a0) % (2 * np.pi) < (a1 - a0) % (2 * np.pi)
    sweep = (a1 - a0) % (2 * np.pi) if ccw else -((a0 - a1) % (2 * np.pi))
    dense_angles = a0 + sweep * _DENSE
    arc = centre + radius * np.stack([np.cos(dense_angles), np.sin(dense_angles)], 1)
    phi = sweep / count
    segs, pts = [], []
    for i in range(count):
        b0, b1 = a0 + i * phi, a0 + (i + 1) * phi
        q0 = centre + radius * np.array([np.cos(b0), np.sin(b0)])
        q1 = centre + radius * np.array([np.cos(b1), np.sin(b1)])
        mid = 0.5 * (b0 + b1)
        c = centre + radius / np.cos(phi / 2) * np.array([np.cos(mid), np.sin(mid)])
        segs.append((q0, c, q1))
        pts.append(quadratic_points(q0, c, q1, _DENSE))
    segs[0] = (p0, segs[0][1], segs[0][2])
    segs[-1] = (segs[-1][0], segs[-1][1], p1)
    return arc, segs, pts


# --- panels --------------------------------------------------------------------------------------

def edge_curve(start: np.ndarray, end: np.ndarray, relative: np.ndarray | None, samples: int) -> np.ndarray:
    """Points along one edge (samples, 2), start and end included."""
    if relative is None:
        t = np.linspace(0.0, 1.0, samples)[:, None]
        return start + t * (end - start)
    c = control_to_absolute(start, end, np.asarray(relative, float))
    return quadratic_points(start, c, end, np.linspace(0.0, 1.0, samples))


def edge_length(start: np.ndarray, end: np.ndarray, relative: np.ndarray | None) -> float:
    """Length of one edge (cm)."""
    if relative is None:
        return float(np.linalg.norm(end - start))
    return quadratic_length(start, control_to_absolute(start, end, np.asarray(relative, float)), end)


def edge_arrays(vertices: np.ndarray, starts: np.ndarray, ends: np.ndarray, relative: np.ndarray):
    """Vectorised edge frames: vertices (v, 2), start/end indices (n,), relative controls (n, 2).

    Straight edges carry the relative control (0.5, 0), which makes the quadratic a straight line.
    Returns (p0 (n, 2), control (n, 2) absolute, p1 (n, 2)).
    """
    p0, p1 = vertices[starts], vertices[ends]
    return p0, control_to_absolute(p0, p1, relative), p1


def quadratic_lengths(p0: np.ndarray, control: np.ndarray, p1: np.ndarray) -> np.ndarray:
    """Arc lengths (n,) of n quadratic Beziers given as (n, 2) arrays (Gauss-Legendre, 16 nodes)."""
    t = _GL_T[None, :, None]  # (1, 16, 1)
    d = 2 * (1 - t) * (control - p0)[:, None, :] + 2 * t * (p1 - control)[:, None, :]  # (n, 16, 2)
    return np.sqrt((d * d).sum(-1)) @ _GL_W


def panel_outline(panel, samples_per_edge: int = 12) -> np.ndarray:
    """Closed outline polyline (n_edges * (samples_per_edge - 1), 2), without repeating the first point."""
    v = panel.vertex_array
    parts = [edge_curve(v[e.start], v[e.end], e.curvature, samples_per_edge)[:-1] for e in panel.edges]
    return np.concatenate(parts, axis=0)


def loop_areas(p0: np.ndarray, p1: np.ndarray, *, control: np.ndarray | None = None,
               first: np.ndarray | None = None) -> np.ndarray:
    """Signed areas (cm^2, > 0 counter-clockwise) of closed loops of edges, one loop or many at once.

    p0, p1: (E, 2) float edge starts and ends, each loop's edges consecutive and in loop order;
    control: (E, 2) float absolute quadratic control points, or None where all edges are straight
    (a polygon: ``p1`` is ``p0`` shifted by one); first: (L,) int the first edge of each loop, or
    None for one loop -> (L,) float.

    Green's theorem gives 1/2 (p0 x p1) per straight edge (the shoelace term) and
    1/2 [2/3 (p0 x c + c x p1) + 1/3 (p0 x p1)] per quadratic edge (x the 2D cross product), exact.
    """
    def cross(a, b):
        return a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]

    if control is None:
        terms = cross(p0, p1)
    else:
        terms = 2.0 / 3.0 * (cross(p0, control) + cross(control, p1)) + cross(p0, p1) / 3.0
    return 0.5 * (terms.sum(keepdims=True) if first is None else np.add.reduceat(terms, first))


def signed_area(polygon: np.ndarray) -> float:
    """Shoelace signed area (cm^2, > 0 counter-clockwise) of one closed polygon (n, 2), e.g. a sampled outline.

    The sum :func:`loop_areas` takes over the polygon's sides, written with dot products: the drawing
    places panel names by distance to the centroid that divides by this value, and there the last
    bit of a different summation order moves names of symmetric panels."""
    x, y = polygon[:, 0], polygon[:, 1]
    return 0.5 * float(x[:-1] @ y[1:] - x[1:] @ y[:-1] + x[-1] * y[0] - x[0] * y[-1])


def panel_area(panel) -> float:
    """Exact signed area of a panel's loop of straight and quadratic edges (cm^2); > 0 counter-clockwise."""
    p0, control, p1 = panel.edge_frames
    return float(loop_areas(p0, p1, control=control)[0])


def lowest_left_index(points: np.ndarray) -> int:
    """Index of the lowest-left point: the minimum of x + y (stable under small tilts)."""
    key = points[:, 0] + points[:, 1]
    return int(np.argmin(np.round(key, tol.LOWEST_LEFT_DECIMALS)))


def segment_crossings(pts: np.ndarray, nxt: np.ndarray, panel: np.ndarray, *, first_only: bool = False) -> np.ndarray:
    """(k, 2) pairs i < j of segments (i, nxt[i]) of the same panel that properly cross, sorted by i
    then j; adjacent segments excluded. With ``first_only``, at most the first pair.

    Sweep and prune over the segments' bounding boxes: sorted by their low end along the axis that pairs
    fewer boxes, each segment is paired with the later ones that begin before it ends there; the pairs
    go through the other axis's overlap test ``PAIR_CHUNK`` at a time, and the orientation test runs on
    those that remain. Memory O(n + chunk), time O(n log n + overlapping pairs)."""
    a, b = pts, pts[nxt]
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    scale = max(float(np.ptp(pts, axis=0).max()), tol.CROSSING_EXTENT_CM) ** 2 * tol.CROSSING_RELATIVE
    axis, order, count = min((_sweep(k, lo[:, k], hi[:, k]) for k in (0, 1)), key=lambda s: int(s[2].sum()))
    other = 1 - axis
    total = np.cumsum(count)
    found, start = [], 0
    while start < len(pts):
        stop = max(int(np.searchsorted(total, (total[start - 1] if start else 0) + PAIR_CHUNK, side="right")),
                   start + 1)
        n = count[start:stop]
        p = np.repeat(np.arange(start, stop), n)  # sorted positions of the pairs, p < q
        q = p + 1 + np.arange(len(p)) - np.repeat(np.cumsum(n) - n, n)
        i, j = order[p], order[q]
        keep = ((lo[i, other] <= hi[j, other]) & (lo[j, other] <= hi[i, other]) & (panel[i] == panel[j])
                & (nxt[i] != j) & (nxt[j] != i))
        i, j = np.minimum(i[keep], j[keep]), np.maximum(i[keep], j[keep])
        hit = _properly_cross(a[i], b[i], a[j], b[j], scale)
        if hit.any():
            found.append(np.stack([i[hit], j[hit]], axis=1))
            if first_only:
                found = [_sorted_pairs(np.concatenate(found))[:1]]
        start = stop
    if not found:
        return np.zeros((0, 2), dtype=np.int64)
    hits = _sorted_pairs(np.concatenate(found))
    return hits[:1] if first_only else hits


def _sweep(axis: int, lo: np.ndarray, hi: np.ndarray) -> tuple[int, np.ndarray, np.ndarray]:
    """Intervals [lo, hi] (n,) along ``axis`` -> (axis, order by lo (n,), pairs per sorted interval (n,)):
    interval ``order[p]`` overlaps ``order[p + 1 : p + 1 + count[p]]`` and no later one."""
    order = np.argsort(lo, kind="stable")
    end = np.searchsorted(lo[order], hi[order], side="right")
    return axis, order, np.maximum(end - np.arange(len(lo)) - 1, 0)


def _properly_cross(A, B, C, D, scale: float) -> np.ndarray:
    """Whether segments AB and CD (each (n, 2)) cross: both orientation products below ``-scale``."""
    def orient(p, q, r):
        return (q[:, 0] - p[:, 0]) * (r[:, 1] - p[:, 1]) - (q[:, 1] - p[:, 1]) * (r[:, 0] - p[:, 0])

    return (orient(C, D, A) * orient(C, D, B) < -scale) & (orient(A, B, C) * orient(A, B, D) < -scale)


def _sorted_pairs(pairs: np.ndarray) -> np.ndarray:
    return pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]


def first_close_pair(points: np.ndarray, group: np.ndarray, distance: float) -> tuple[int, int, float] | None:
    """The first pair i < j (smallest i, then j) of points (n, 2) of one group (n,) whose distance
    ``|points[i] - points[j]|`` is below ``distance``, with that distance; None when there is none.

    Up to 256 points, all pairs at once (cheapest). Beyond, per group (each one contiguous run): a k-d
    tree finds every point's nearest other point, O(n log n) time and O(n) memory, and the first point
    whose nearest lies within (a hair above) ``distance`` is checked with the norm against all points
    in reach."""
    if len(points) <= 256:
        d = np.linalg.norm(points[:, None, :] - points[None, :, :], axis=-1)  # (n, n)
        d[group[:, None] != group[None, :]] = np.inf
        np.fill_diagonal(d, np.inf)
        close = np.argwhere(d < distance)
        if not len(close):
            return None
        i, j = sorted(close[0])
        return int(i), int(j), float(d[i, j])
    from scipy.spatial import cKDTree

    reach = distance * (1.0 + 1e-9)  # the tree's distances may differ from the norm in the last bit
    bounds = np.r_[0, np.nonzero(np.diff(group))[0] + 1, len(points)]
    for lo, hi in zip(bounds[:-1], bounds[1:]):
        block = points[lo:hi]
        if len(block) < 2:
            continue
        tree = cKDTree(block)
        nearest = tree.query(block, k=2)[0][:, 1]
        for i in np.nonzero(nearest <= reach)[0]:
            others = np.asarray(tree.query_ball_point(block[i], reach), dtype=np.int64)
            others = np.sort(others[others != i])
            d = np.linalg.norm(block[i][None, :] - block[others], axis=-1)
            close = np.nonzero(d < distance)[0]
            if len(close):
                return int(lo + i), int(lo + others[close[0]]), float(d[close[0]])
    return None


def polygon_self_intersections(polygon: np.ndarray) -> list[tuple[int, int]]:
    """Pairs (i, j) of non-adjacent segments of one closed polygon (n, 2) that cross."""
    n = len(polygon)
    hits = segment_crossings(polygon, (np.arange(n) + 1) % n, np.zeros(n, dtype=np.int64))
    return [(int(i), int(j)) for i, j in hits]


# --- 3D placement --------------------------------------------------------------------------------

def rotation_matrix_xyz(degrees) -> np.ndarray:
    """XYZ Euler angles in degrees -> (3, 3) matrix R = Rz @ Ry @ Rx (Maya's XYZ order)."""
    rx, ry, rz = np.radians(np.asarray(degrees, dtype=np.float64))
    cx, sx, cy, sy, cz, sz = np.cos(rx), np.sin(rx), np.cos(ry), np.sin(ry), np.cos(rz), np.sin(rz)
    Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def matrix_to_euler_xyz(R: np.ndarray) -> np.ndarray:
    """Inverse of :func:`rotation_matrix_xyz` -> degrees (3,)."""
    sy = -R[2, 0]
    if abs(sy) < 1 - tol.GIMBAL_LOCK:
        ry = np.arcsin(sy)
        rx = np.arctan2(R[2, 1], R[2, 2])
        rz = np.arctan2(R[1, 0], R[0, 0])
    else:  # gimbal lock: put everything into rx
        ry = np.pi / 2 * np.sign(sy)
        rz = 0.0
        rx = np.arctan2(R[0, 1] * np.sign(sy), R[1, 1])
    return np.degrees([rx, ry, rz])


def place_points(points_2d: np.ndarray, rotation_deg, translation) -> np.ndarray:
    """Panel-local points (n, 2) -> world points (n, 3), cm."""
    pts = np.concatenate([np.asarray(points_2d, float).reshape(-1, 2), np.zeros((len(points_2d), 1))], axis=1)
    return pts @ rotation_matrix_xyz(rotation_deg).T + np.asarray(translation, float)


def panel_vertices_3d(panel) -> np.ndarray:
    """World positions (n_vertices, 3) of a panel's vertices."""
    return place_points(panel.vertex_array, panel.rotation, panel.translation)


def edge_midpoint_2d(panel, index: int) -> np.ndarray:
    """The curve point at t = 0.5 of edge ``index`` (2,)."""
    start, end, control = panel.edge_points(index)
    if control is None:
        return 0.5 * (start + end)
    return quadratic_points(start, control, end, np.array([0.5]))[0]


def edge_midpoint_3d(panel, index: int) -> np.ndarray:
    """World position (3,) of the curve midpoint of edge ``index``."""
    return place_points(edge_midpoint_2d(panel, index)[None], panel.rotation, panel.translation)[0]


def panel_normal(panel) -> np.ndarray:
    """World normal (3,) of a placed panel: local +z rotated (the front of a CCW loop)."""
    return rotation_matrix_xyz(panel.rotation)[:, 2]


def stitch_lengths(pattern, stitch) -> tuple[float, float]:
    """Lengths (cm) of the two edges of a stitch."""
    a, b = stitch.refs
    return (float(pattern.panels[a.panel].edge_lengths[a.edge]),
            float(pattern.panels[b.panel].edge_lengths[b.edge]))


def length_ratio(a: float, b: float) -> float:
    """Longer over shorter of two lengths (1.0 = equal), the shorter floored at ``RATIO_FLOOR_CM``."""
    return max(a, b) / max(min(a, b), tol.RATIO_FLOOR_CM)


def stitch_length_ratio(pattern, stitch) -> float:
    """Longer over shorter edge length of a stitch (1.0 = equal; gathered seams go above 2)."""
    return length_ratio(*stitch_lengths(pattern, stitch))

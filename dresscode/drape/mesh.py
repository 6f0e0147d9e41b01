"""Panels to one garment mesh: seam-matched boundary sampling, Triangle meshing, UVs, 3D placement.

Every stitched edge pair is resampled with the SAME number of vertices, each edge uniformly by arc
length, paired in the direction the 3D placement implies (stitched edges mostly run opposite ways).
Free edges get their own count. Each panel's boundary is meshed by Shewchuk's Triangle (``Y``: no
vertex is added on the boundary, so the seam samples survive). The mesh keeps panels apart: welding
is a map (``weld``) from mesh vertices to simulation particles, so that UVs stay per panel.

    garment = mesh_pattern(pattern, edge_cm=2.0)
    garment.vertices      # (n, 3) float64 m, the flat panels placed around the body
    garment.seam_pairs    # (k, 2) int64 mesh vertices sewn together
    garment.weld          # (n,) int64 particle of each vertex after welding
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from dresscode.drape.quality import DrapeError, FailureReason, gather_allowance
from dresscode.pattern.core import EdgeRef, Pattern
from dresscode.pattern.geometry import edge_curve, place_points

_DENSE = 129  # samples per edge to measure arc length before resampling
HEAVY_GATHER_RATIO = 1.25  # stitched edges differing by more: a heavy gather, judged as a junction
                           # (the shallow-arc gather allowance of quality.gather_allowance holds below)


# --- pure array helpers --------------------------------------------------------------------------

def resample_curve(curve: np.ndarray, segments: int) -> np.ndarray:
    """Dense curve (m, d) -> (segments + 1, d) points uniformly spaced by arc length, ends kept."""
    steps = np.linalg.norm(np.diff(curve, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(steps)])
    targets = np.linspace(0.0, cum[-1], segments + 1)
    out = np.stack([np.interp(targets, cum, curve[:, d]) for d in range(curve.shape[1])], axis=1)
    out[0], out[-1] = curve[0], curve[-1]
    return out


def union_find(count: int, pairs: np.ndarray) -> np.ndarray:
    """Connected components of ``count`` nodes joined by ``pairs`` (k, 2) -> (count,) labels 0..c-1,
    numbered in order of each component's smallest node."""
    parent = np.arange(count)

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for a, b in pairs:
        ra, rb = root(int(a)), root(int(b))
        if ra != rb:
            parent[max(ra, rb)] = min(ra, rb)
    roots = np.array([root(i) for i in range(count)])
    _, labels = np.unique(roots, return_inverse=True)
    return labels.astype(np.int64)


def triangulate_polygon(boundary: np.ndarray, max_area: float, min_angle_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """Mesh a closed boundary loop (b, 2) without adding boundary vertices.

    Returns (points (p, 2), triangles (t, 3) int64, counter-clockwise); ``points[:b] == boundary``."""
    import triangle

    b = len(boundary)
    segments = np.stack([np.arange(b), (np.arange(b) + 1) % b], axis=1)
    out = triangle.triangulate({"vertices": boundary, "segments": segments},
                               f"pq{min_angle_deg:g}a{max_area:.6g}YQ")
    points, tris = np.asarray(out["vertices"], float), np.asarray(out.get("triangles", np.zeros((0, 3))), np.int64)
    if len(points) < b or not np.allclose(points[:b], boundary):
        raise DrapeError("triangle moved boundary vertices", reason=FailureReason.MESHING)
    d1, d2 = points[tris[:, 1]] - points[tris[:, 0]], points[tris[:, 2]] - points[tris[:, 0]]
    cw = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0] < 0
    tris[cw] = tris[cw][:, [0, 2, 1]]
    return points, tris


# --- the garment mesh ----------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class GarmentMesh:
    """The meshed pattern: panels side by side (unwelded), seams as vertex pairs.

    vertices (n, 3) float64 m: the flat panels at their 3D placement (the rest shape, rigidly moved);
    rest (n, 2) float64 cm: panel-local 2D coordinates; uv (n, 2) float64 (``rest / uv_tile_cm``,
    from the panel's lower-left corner); faces (m, 3) int64, counter-clockwise on the panel (normals
    point to the panel's front, away from the body); vertex_panel (n,) / face_panel (m,) int32 into
    ``panel_names``; seam_pairs (k, 2) int64; seam_stitch (k,) int32 the stitch of each pair;
    seam_end (k,) bool: the pair is the first or last of its stitch (a seam's end, at a corner);
    seam_ratio (k,) float64: longer / shorter stitched edge length of the pair's stitch (1: a plain
    seam, > 1: a gather); seam_spacing_cm (k,) float64: the pair points' spacing along the shorter edge;
    edge_vertices: (panel, edge) -> (s + 1,) int64 vertices along that edge, start to end.
    """

    vertices: np.ndarray
    rest: np.ndarray
    uv: np.ndarray
    faces: np.ndarray
    vertex_panel: np.ndarray
    face_panel: np.ndarray
    panel_names: tuple[str, ...]
    seam_pairs: np.ndarray
    seam_stitch: np.ndarray
    seam_end: np.ndarray
    seam_ratio: np.ndarray
    seam_spacing_cm: np.ndarray
    edge_vertices: dict[tuple[str, int], np.ndarray]
    name: str = "garment"

    @property
    def vertex_count(self) -> int:
        return len(self.vertices)

    @cached_property
    def weld(self) -> np.ndarray:
        """(n,) int64: the simulation particle of every vertex once stitched pairs are merged."""
        return union_find(self.vertex_count, self.seam_pairs)

    @property
    def seam_gathered(self) -> np.ndarray:
        """(k,) bool: the pair's stitch joins edges whose lengths differ by > 25 % (a heavy gather)."""
        return self.seam_ratio > HEAVY_GATHER_RATIO

    @cached_property
    def seam_allowance_mm(self) -> np.ndarray:
        """(k,) float64 mm: the gap a pair's gather leaves open at the weld (``gather_allowance`` of
        its stitch's ratio and spacing): 0 on plain seams and on heavy gathers, which the junction
        bound takes instead (past 25 % the shallow-arc estimate no longer holds)."""
        allowance = gather_allowance(self.seam_ratio, self.seam_spacing_cm * 10.0)
        return np.where(self.seam_gathered, 0.0, allowance)

    @cached_property
    def seam_junction(self) -> np.ndarray:
        """(k,) bool: seam pairs at a corner (a seam's ends, or a junction whose particle merges 3+
        vertices: armpits, crotch) or on a heavily gathered seam. Corners may stay apart while sewing
        (body creases hold them) and gathers too (the longer edge must buckle to close); the weld closes
        them all. The seam-gap gate looks at the other pairs (milder gathers with their allowance,
        ``seam_allowance_mm``); these get the looser corner bound."""
        size = np.bincount(self.weld, minlength=self.particle_count)
        return self.seam_end | self.seam_gathered | (size[self.weld[self.seam_pairs[:, 0]]] > 2)

    @property
    def particle_count(self) -> int:
        return int(self.weld.max()) + 1 if len(self.weld) else 0

    @cached_property
    def welded_faces(self) -> np.ndarray:
        """(m', 3) int64 faces over particles; faces that a weld collapsed are dropped."""
        f = self.weld[self.faces]
        keep = (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])
        return f[keep]

    @cached_property
    def kept_faces(self) -> np.ndarray:
        """(m',) int64 indices into ``faces`` of the faces in ``welded_faces``."""
        f = self.weld[self.faces]
        return np.nonzero((f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2]))[0]

    @cached_property
    def edges(self) -> np.ndarray:
        """(e, 2) int64 unique unwelded mesh edges (i < j)."""
        e = np.concatenate([self.faces[:, [0, 1]], self.faces[:, [1, 2]], self.faces[:, [2, 0]]])
        return np.unique(np.sort(e, axis=1), axis=0)

    @cached_property
    def edge_rest_lengths(self) -> np.ndarray:
        """(e,) float64 flat length of every edge in ``edges``, m."""
        return np.linalg.norm(self.rest[self.edges[:, 0]] - self.rest[self.edges[:, 1]], axis=1) / 100.0

    def junction_edges(self, radius_cm: float) -> np.ndarray:
        """(e,) bool: edges of ``edges`` whose midpoint lies within ``radius_cm`` on its flat panel of a
        corner the seam-gap gate gives its corner bound (``seam_junction``): a junction vertex, one whose
        particle merges 3+ vertices (an armpit, a crotch), or a seam's end (a sleeve's underarm seam at
        its hem). The weld pulls a corner's vertices together across up to the junction gap bound, so the
        first ring of cloth around it stretches more than anywhere else (the stretch gate's junction
        bound; a generated tee's sleeve-hem corner: 6 edges 40-63 % stretched, out of sight under the arm)."""
        size = np.bincount(self.weld, minlength=self.particle_count)
        junction = size[self.weld] > 2
        junction[self.seam_pairs[self.seam_end].ravel()] = True
        out = np.zeros(len(self.edges), bool)
        if not junction.any():
            return out
        from scipy.spatial import cKDTree

        mid = 0.5 * (self.rest[self.edges[:, 0]] + self.rest[self.edges[:, 1]])
        panel = self.vertex_panel[self.edges[:, 0]]
        for index in np.unique(self.vertex_panel[junction]):
            corners, edges = np.nonzero(junction & (self.vertex_panel == index))[0], panel == index
            distance, _ = cKDTree(self.rest[corners]).query(mid[edges])
            out[np.nonzero(edges)[0]] = distance <= radius_cm
        return out

    def vertices_as_particles(self) -> np.ndarray:
        """(p, 3) the flat placement averaged per particle (the welded start of a drape)."""
        out = np.zeros((self.particle_count, 3))
        np.add.at(out, self.weld, self.vertices)
        return out / np.bincount(self.weld, minlength=self.particle_count)[:, None]

    def positions_of(self, particles: np.ndarray) -> np.ndarray:
        """Particle positions (p, 3) -> vertex positions (n, 3)."""
        return np.asarray(particles)[self.weld]


def _edge_lengths(pattern: Pattern) -> dict[EdgeRef, float]:
    return {EdgeRef(name, i): float(length) for name, panel in pattern.panels.items()
            for i, length in enumerate(panel.edge_lengths)}


def _dense_edge(pattern: Pattern, ref: EdgeRef) -> np.ndarray:
    start, end, _ = pattern.panels[ref.panel].edge_points(ref.edge)
    return edge_curve(start, end, pattern.panels[ref.panel].edges[ref.edge].curvature, _DENSE)


def _runs_opposite(pattern: Pattern, a: EdgeRef, b: EdgeRef, *, right_wrong: bool = False,
                   margin: float = 0.15) -> bool:
    """Do stitched edges a and b run in opposite directions (pair a's start with b's end)?

    Two panels sewn into one surface, both facing out, traverse their shared edge in opposite
    directions: that is the default (the same direction for a GarmentCode ``right_wrong`` stitch).
    The 3D placement overrides it when it clearly says otherwise: pairing start-start/end-end vs
    start-end/end-start by endpoint distance, raw plus with each edge centred on its midpoint (the
    shape term decides for panels placed far apart). A perpendicular placement (a hood on a
    neckline) is ambiguous and keeps the default."""
    pa = place_points(_dense_edge(pattern, a)[[0, -1]], pattern.panels[a.panel].rotation, pattern.panels[a.panel].translation)
    pb = place_points(_dense_edge(pattern, b)[[0, -1]], pattern.panels[b.panel].rotation, pattern.panels[b.panel].translation)
    ca, cb = pa - pa.mean(0), pb - pb.mean(0)
    same = np.linalg.norm(pa - pb, axis=1).sum() + np.linalg.norm(ca - cb, axis=1).sum()
    flip = np.linalg.norm(pa - pb[::-1], axis=1).sum() + np.linalg.norm(ca - cb[::-1], axis=1).sum()
    if abs(same - flip) <= margin * (same + flip):
        return not right_wrong
    return bool(flip < same)


def seam_segments(pattern: Pattern, edge_cm: float) -> dict[EdgeRef, int]:
    """Segments per edge: stitched pairs share one count (from the longer edge), free edges their own."""
    lengths = _edge_lengths(pattern)
    counts = {ref: max(1, int(np.ceil(length / edge_cm - 0.25))) for ref, length in lengths.items()}
    seen: dict[EdgeRef, int] = {}
    for i, stitch in enumerate(pattern.stitches):
        for ref in stitch.refs:
            if ref not in lengths:
                raise DrapeError(f"stitch {i} names a missing edge {ref.panel}:{ref.edge}", reason=FailureReason.PATTERN)
            if ref in seen and seen[ref] != i:
                raise DrapeError(f"edge {ref.panel}:{ref.edge} is in stitches {seen[ref]} and {i}",
                                 reason=FailureReason.PATTERN)
            seen[ref] = i
        n = max(counts[stitch.a], counts[stitch.b])
        counts[stitch.a] = counts[stitch.b] = n
    return counts


def _mesh_panel(pattern: Pattern, name: str, counts: dict[EdgeRef, int], max_area: float, min_angle_deg: float
                ) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """One panel's boundary resampled at ``counts`` segments per edge and meshed by Triangle.

    Returns (points (p, 2) cm, triangles (t, 3) int64, per edge the (s + 1,) int64 indices into
    ``points`` of its vertices, start to end)."""
    panel = pattern.panels[name]
    parts, starts = [], []
    for i in range(panel.edge_count):
        pts = resample_curve(_dense_edge(pattern, EdgeRef(name, i)), counts[EdgeRef(name, i)])
        starts.append(sum(len(p) for p in parts))
        parts.append(pts[:-1])
    boundary = np.concatenate(parts)
    b = len(boundary)
    try:
        points, tris = triangulate_polygon(boundary, max_area, min_angle_deg)
    except DrapeError:
        raise
    except Exception as err:  # noqa: BLE001 -- Triangle fails with assorted errors on a broken outline
        raise DrapeError(f"panel '{name}': meshing failed: {err}", reason=FailureReason.MESHING) from err
    if len(tris) == 0:
        raise DrapeError(f"panel '{name}': meshing gave no triangles", reason=FailureReason.MESHING)
    edges = [(starts[i] + np.arange(counts[EdgeRef(name, i)] + 1)) % b for i in range(panel.edge_count)]
    return points, tris, edges


def _pair_stitches(pattern: Pattern, edge_vertices: dict[tuple[str, int], np.ndarray]
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The vertex pairs of every stitch, in the direction the placement implies (see ``_runs_opposite``).

    Returns (seam_pairs (k, 2) int64, seam_stitch (k,) int32, seam_end (k,) bool, seam_ratio (k,)
    float64, seam_spacing_cm (k,) float64) as :class:`GarmentMesh` keeps them."""
    pairs, owner, ends, ratios, spacings = [], [], [], [], []
    lengths = _edge_lengths(pattern)
    for i, stitch in enumerate(pattern.stitches):
        va = edge_vertices[(stitch.a.panel, stitch.a.edge)]
        vb = edge_vertices[(stitch.b.panel, stitch.b.edge)]
        if _runs_opposite(pattern, stitch.a, stitch.b, right_wrong=stitch.right_wrong):
            vb = vb[::-1]
        keep = va != vb
        pairs.append(np.stack([va[keep], vb[keep]], axis=1))
        owner.append(np.full(int(keep.sum()), i, np.int32))
        end = np.zeros(len(va), bool)
        end[[0, -1]] = True
        ends.append(end[keep])
        shorter, longer = sorted((lengths[stitch.a], lengths[stitch.b]))
        # lengths equal up to their floating-point rounding (mirrored panels: 2e-16) make a plain seam
        ratio = 1.0 if longer - shorter <= 1e-12 * longer else longer / shorter
        ratios.append(np.full(int(keep.sum()), ratio))
        spacings.append(np.full(int(keep.sum()), shorter / (len(va) - 1)))  # both edges have len(va) - 1 segments
    if not pairs:
        return (np.zeros((0, 2), np.int64), np.zeros(0, np.int32), np.zeros(0, bool), np.zeros(0), np.zeros(0))
    return (np.concatenate(pairs).astype(np.int64), np.concatenate(owner), np.concatenate(ends),
            np.concatenate(ratios), np.concatenate(spacings))


def mesh_pattern(pattern: Pattern, *, edge_cm: float = 2.0, min_angle_deg: float = 25.0,
                 uv_tile_cm: float = 25.0) -> GarmentMesh:
    """Triangulate every panel at ``edge_cm``, place it in 3D, and pair the stitched edges' vertices."""
    if not pattern.panels:
        raise DrapeError("pattern has no panels", reason=FailureReason.PATTERN)
    counts = seam_segments(pattern, edge_cm)
    max_area = 0.62 * edge_cm ** 2  # equilateral of side h: 0.43 h^2; this bound gives a mean edge of ~h
    names = tuple(pattern.panels)
    verts, rests, uvs, faces, vpanel, fpanel = [], [], [], [], [], []
    edge_vertices: dict[tuple[str, int], np.ndarray] = {}
    offset = 0
    for pid, name in enumerate(names):
        panel = pattern.panels[name]
        points, tris, edges = _mesh_panel(pattern, name, counts, max_area, min_angle_deg)
        for i, local in enumerate(edges):
            edge_vertices[(name, i)] = offset + local
        verts.append(place_points(points, panel.rotation, panel.translation) / 100.0)
        rests.append(points)
        uvs.append((points - points.min(0)) / uv_tile_cm)
        faces.append(tris + offset)
        vpanel.append(np.full(len(points), pid, np.int32))
        fpanel.append(np.full(len(tris), pid, np.int32))
        offset += len(points)
    seam, owner, ends, ratio, spacing = _pair_stitches(pattern, edge_vertices)
    return GarmentMesh(vertices=np.concatenate(verts), rest=np.concatenate(rests), uv=np.concatenate(uvs),
                       faces=np.concatenate(faces), vertex_panel=np.concatenate(vpanel),
                       face_panel=np.concatenate(fpanel), panel_names=names, seam_pairs=seam, seam_stitch=owner,
                       seam_end=ends, seam_ratio=ratio, seam_spacing_cm=spacing, edge_vertices=edge_vertices,
                       name=pattern.name)

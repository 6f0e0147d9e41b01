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

from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np

from dresscode.drape.quality import DrapeError, FailureReason
from dresscode.pattern.core import EdgeRef, Pattern
from dresscode.pattern.geometry import edge_curve, place_points

_DENSE = 129  # samples per edge to measure arc length before resampling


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
    seam_gathered (k,) bool: the pair's stitch joins edges whose lengths differ by > 25 % (a gather);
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
    seam_gathered: np.ndarray
    edge_vertices: dict[tuple[str, int], np.ndarray]
    name: str = "garment"

    @property
    def vertex_count(self) -> int:
        return len(self.vertices)

    @cached_property
    def weld(self) -> np.ndarray:
        """(n,) int64: the simulation particle of every vertex once stitched pairs are merged."""
        return union_find(self.vertex_count, self.seam_pairs)

    @cached_property
    def seam_junction(self) -> np.ndarray:
        """(k,) bool: seam pairs at a corner (a seam's ends, or a junction whose particle merges 3+
        vertices: armpits, crotch) or on a gathered seam. Corners may stay apart while sewing (body
        creases hold them) and gathers too (the longer edge must buckle to close); the weld closes
        them all. The seam-gap gate looks at the other pairs; these get the looser corner bound."""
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
        for i in range(panel.edge_count):
            n = counts[EdgeRef(name, i)]
            edge_vertices[(name, i)] = offset + (starts[i] + np.arange(n + 1)) % b
        verts.append(place_points(points, panel.rotation, panel.translation) / 100.0)
        rests.append(points)
        uvs.append((points - points.min(0)) / uv_tile_cm)
        faces.append(tris + offset)
        vpanel.append(np.full(len(points), pid, np.int32))
        fpanel.append(np.full(len(tris), pid, np.int32))
        offset += len(points)
    pairs, owner, ends, gathered = [], [], [], []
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
        la, lb = lengths[stitch.a], lengths[stitch.b]
        gathered.append(np.full(int(keep.sum()), max(la, lb) > 1.25 * min(la, lb)))
    seam = np.concatenate(pairs) if pairs else np.zeros((0, 2), np.int64)
    return GarmentMesh(vertices=np.concatenate(verts), rest=np.concatenate(rests), uv=np.concatenate(uvs),
                       faces=np.concatenate(faces), vertex_panel=np.concatenate(vpanel),
                       face_panel=np.concatenate(fpanel), panel_names=names, seam_pairs=seam.astype(np.int64),
                       seam_stitch=np.concatenate(owner) if owner else np.zeros(0, np.int32),
                       seam_end=np.concatenate(ends) if ends else np.zeros(0, bool),
                       seam_gathered=np.concatenate(gathered) if gathered else np.zeros(0, bool),
                       edge_vertices=edge_vertices, name=pattern.name)


# --- placement on the body: trouser legs wrapped around the legs -----------------------------------

def leg_tubes(garment: GarmentMesh, crotch_y: float, *, below: float = 0.10) -> list[tuple[int, int]]:
    """Panel pairs sewn into a trouser leg: two panels joined by 2+ stitches (inseam, side seam)
    that both reach ``below`` m under the crotch. (panel index, panel index) pairs, each panel once."""
    count: dict[tuple[int, int], int] = {}
    for s in np.unique(garment.seam_stitch):
        pairs = garment.seam_pairs[garment.seam_stitch == s]
        pa, pb = (int(garment.vertex_panel[pairs[0, k]]) for k in (0, 1))
        if pa != pb and garment.vertices[pairs.ravel(), 1].min() < crotch_y - below:
            key = (min(pa, pb), max(pa, pb))
            count[key] = count.get(key, 0) + 1
    tubes, used = [], set()
    for (pa, pb), n in sorted(count.items()):
        if n >= 2 and pa not in used and pb not in used:
            tubes.append((pa, pb))
            used |= {pa, pb}
    return tubes


def _leg_sections(body_vertices: np.ndarray, ys: np.ndarray, side: float, cx: float, band: float
                  ) -> tuple[np.ndarray, np.ndarray]:
    """The body's leg on ``side`` (+1: x > cx) at heights ``ys`` (r,): centres (r, 2) (x, z) m, the
    middle of each slice's bounding box, and radii (r,) m, the farthest slice point from it."""
    centres, radii = np.full((len(ys), 2), np.nan), np.zeros(len(ys))
    for i, y in enumerate(ys):
        p = body_vertices[(np.abs(body_vertices[:, 1] - y) < band) & (side * (body_vertices[:, 0] - cx) > 0)][:, [0, 2]]
        if len(p):
            centres[i] = 0.5 * (p.min(0) + p.max(0))
            radii[i] = np.linalg.norm(p - centres[i], axis=1).max()
    ok = ~np.isnan(centres[:, 0])
    if not ok.any():
        raise DrapeError("no leg of the body under the trouser panels", reason=FailureReason.PATTERN)
    for d in (0, 1):
        centres[:, d] = np.interp(ys, ys[ok], centres[ok, d])
    return centres, np.interp(ys, ys[ok], radii[ok])


def _outline_extents(garment: GarmentMesh, panel: str, v: np.ndarray, ys: np.ndarray, centres: np.ndarray,
                     tangent: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where the outline of ``panel`` crosses each height ``ys`` (r,), as positions along ``tangent``
    from the leg's centre at that height: (lo (r,), hi (r,)) m, held constant past the panel's ends.

    The outline, not the vertices of a 2 cm row: a row's vertices miss the corners of a curved or
    slanted hem (rows of the old way were up to 4 cm narrow there, so the two panels' arcs overlapped
    by as much at the hem and sewed through each other)."""
    ring = np.concatenate([garment.edge_vertices[(panel, e)][:-1] for e in
                           sorted(e for p, e in garment.edge_vertices if p == panel)])
    y = v[ring, 1]
    t = ((v[ring][:, [0, 2]] - _at(ys, centres, y)) @ tangent[[0, 2]])
    y0, y1, t0, t1 = y, np.roll(y, -1), t, np.roll(t, -1)
    lo, hi = np.full(len(ys), np.nan), np.full(len(ys), np.nan)
    level = np.abs(y1 - y0) <= 1e-12  # horizontal segments: both ends count
    for i, h in enumerate(ys):
        cross = (np.minimum(y0, y1) <= h + 1e-9) & (np.maximum(y0, y1) >= h - 1e-9)
        if not cross.any():
            continue
        s, e = cross & ~level, cross & level
        f = np.clip((h - y0[s]) / (y1[s] - y0[s]), 0.0, 1.0)
        tc = np.concatenate([t0[s] + f * (t1[s] - t0[s]), t0[e], t1[e]])
        lo[i], hi[i] = tc.min(), tc.max()
    ok = ~np.isnan(lo)
    return np.interp(ys, ys[ok], lo[ok]), np.interp(ys, ys[ok], hi[ok])


def _at(ys: np.ndarray, table: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Rows ``table`` (r, d) sampled at heights ``ys`` (r,), linearly interpolated at ``y`` (k,) -> (k, d)."""
    return np.stack([np.interp(y, ys, table[:, d]) for d in range(table.shape[1])], axis=1)


def wrap_leg_panels(garment: GarmentMesh, body_vertices: np.ndarray, crotch_y: float, *, blend: float = 0.25,
                    clearance: float = 0.02, row: float = 0.02, knee_y: float | None = None,
                    shorts_above_knee: float = 0.10) -> GarmentMesh:
    """Curve the leg panels of trousers around the body's legs before sewing (a new GarmentMesh).

    The flat placement puts a leg's front panel in front of the thigh and its back panel behind;
    a flared leg's tube is centred outside the knee, so its seam springs press the inseam onto the
    front and the back of the knee and pull straight through the leg (nothing slides it around;
    the seam stays 8-10 cm open). Here each row of a leg panel (``row`` m high) becomes an arc of
    its own width around the leg's centre at that height: the front panel centred on the front,
    the back panel on the back, both at one radius, (front + back width) / 2 pi, but at least the
    leg's radius + ``clearance``, its centre moved out so that the arc keeps ``clearance`` off the
    body's middle (the other leg's arc). The seams then start at the sides of the leg, cm apart.
    Rows keep their lengths (rolled onto a cylinder); the wrap fades in over ``blend`` m below the
    crotch, so the seat and the crotch keep the flat placement. Legs that end more than
    ``shorts_above_knee`` m above ``knee_y`` (shorts) stay flat: they sew flat (and a wrapped jumpsuit's
    shorts did not); legs ending just above the knee did not sew flat (the hem's inseam caught on the
    knee, 7-8 cm open). ``body_vertices`` (n, 3) m."""
    tubes = leg_tubes(garment, crotch_y)
    if not tubes:
        return garment
    v = garment.vertices.copy()
    cx = 0.5 * float(body_vertices[:, 0].min() + body_vertices[:, 0].max())
    up = np.array([0.0, 1.0, 0.0])
    for tube in tubes:
        masks = [garment.vertex_panel == p for p in tube]
        legs = [m & (v[:, 1] < crotch_y) for m in masks]
        x = np.concatenate([v[m, 0] for m in legs]) - cx
        side = float(np.sign(x.mean()))
        if side == 0 or (side * x < -0.02).any():  # a leg crosses the centre: not one leg, keep it flat
            continue
        low = min(float(v[m, 1].min()) for m in legs)
        if knee_y is not None and low > knee_y + shorts_above_knee:
            continue
        ys = np.arange(low, crotch_y + row, row)
        centres, radii = _leg_sections(body_vertices, ys, side, cx, 0.5 * row)
        frames, extents = [], []
        for panel, m, leg in zip(tube, masks, legs):
            pts = v[m]
            normal = np.linalg.svd(pts - pts.mean(0))[2][2]
            normal = normal - normal[1] * up  # panels hang vertically: keep the normal horizontal
            normal /= max(np.linalg.norm(normal), 1e-9)
            mid = np.interp(pts[:, 1].mean(), ys, np.arange(len(ys))).round().astype(int)
            if normal[[0, 2]] @ (pts.mean(0)[[0, 2]] - centres[mid]) < 0:
                normal = -normal
            tangent = np.cross(up, normal)
            lo, hi = _outline_extents(garment, garment.panel_names[panel], v, ys, centres, tangent)
            frames.append((normal, tangent))
            extents.append((lo, hi))
        width = sum(hi - lo for lo, hi in extents)
        radius = np.maximum(width / (2.0 * np.pi), radii + clearance)  # (r,)
        # a wide leg's arc would cross the body's middle into the other leg's: move it outwards
        measured = centres.copy()  # the panels' extents (lo, hi) were measured from these centres
        centres[:, 0] = cx + side * np.maximum(side * (centres[:, 0] - cx), radius + clearance)
        for leg, (normal, tangent), (lo, hi) in zip(legs, frames, extents):
            y = v[leg, 1]
            c, r = _at(ys, centres, y), np.interp(y, ys, radius)  # (k, 2) leg centre (x, z), (k,) arc radius
            # the angle from the panel's middle, in the frame the extents were measured in: measuring it
            # from the moved centre turned both panels of a wide leg towards the inseam (they overlapped
            # there by the move / radius, 20 degrees on wide legs, and sewed through each other)
            t = (v[leg][:, [0, 2]] - _at(ys, measured, y)) @ tangent[[0, 2]]
            angle = (t - np.interp(y, ys, 0.5 * (lo + hi))) / r  # (k,)
            arc = c + r[:, None] * (np.sin(angle)[:, None] * tangent[[0, 2]] + np.cos(angle)[:, None] * normal[[0, 2]])
            w = np.clip((crotch_y - y) / blend, 0.0, 1.0)
            w = (w * w * (3.0 - 2.0 * w))[:, None]  # smoothstep: no kink where the wrap starts
            xz = (1.0 - w) * v[leg][:, [0, 2]] + w * arc
            v[leg, 0], v[leg, 2] = xz[:, 0], xz[:, 1]
    return replace(garment, vertices=v)

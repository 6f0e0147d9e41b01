"""Trouser legs wrapped around the body's legs before sewing.

The flat placement puts a leg's front panel in front of the thigh and its back panel behind it. Sewn
from there, a flared leg's tube is centred outside the knee: its seam springs press the inseam onto
the front and the back of the knee and pull straight through the leg, since nothing slides the
panels around it, and the seam stays 8-10 cm open. ``wrap_leg_panels`` therefore starts every leg
as a tube around the body's leg, with its seams at the leg's sides, cm apart:

- each row of a leg panel (``row`` m high) becomes an arc of its own width around the leg's centre
  at that height, the front panel centred on the front, the back panel on the back;
- both arcs share one radius, (front + back width + 2 ``clearance``) / 2 pi, but at least the leg's
  radius plus ``clearance``: the arcs end ``clearance`` apart at both seams (edge to edge, the two
  panels' triangles crossed there before the sewing began); a wide leg's centre moves outwards so that
  its arc keeps ``clearance`` off the body's middle (the other leg's arc);
- a row's arc spans the panel between its stitched edges (``_seam_extents``), not its outline: a
  curved hem is not a side of the leg;
- rows keep their lengths (they are rolled onto a cylinder), and the wrap fades in over ``blend`` m
  below the crotch, so the seat and the crotch keep the flat placement.

Shorts stay flat: legs that end more than ``shorts_above_knee`` m above the knee sew flat, and
wrapped they do not (a jumpsuit's shorts stay open). Legs that end just above the knee are wrapped:
flat, the hem's inseam catches on the knee and stays 7-8 cm open.

    garment = wrap_leg_panels(mesh_pattern(pants), body_vertices, crotch_y, knee_y=knee_y)
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from dresscode.drape.mesh import GarmentMesh
from dresscode.drape.quality import DrapeError, FailureReason

__all__ = ["leg_tubes", "wrap_leg_panels"]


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


def _at(ys: np.ndarray, table: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Rows ``table`` (r, d) sampled at heights ``ys`` (r,), linearly interpolated at ``y`` (k,) -> (k, d)."""
    return np.stack([np.interp(y, ys, table[:, d]) for d in range(table.shape[1])], axis=1)


def _leg_side(v: np.ndarray, legs: list[np.ndarray], cx: float) -> float:
    """The side of the body's middle (x = ``cx``) that the leg vertices ``v[legs]`` hang on: +1 (x > cx)
    or -1; 0 when they cross the middle by more than 2 cm (not one leg: it stays flat)."""
    x = np.concatenate([v[m, 0] for m in legs]) - cx
    side = float(np.sign(x.mean()))
    return 0.0 if side == 0 or (side * x < -0.02).any() else side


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


def _panel_frame(pts: np.ndarray, ys: np.ndarray, centres: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A leg panel's horizontal frame: (normal (3,), pointing away from the leg's centre, tangent (3,)
    = up x normal). ``pts`` (k, 3) m the panel's placed vertices; centres (r, 2) at heights ys (r,)."""
    up = np.array([0.0, 1.0, 0.0])
    normal = np.linalg.svd(pts - pts.mean(0))[2][2]
    normal = normal - normal[1] * up  # panels hang vertically: keep the normal horizontal
    normal /= max(np.linalg.norm(normal), 1e-9)
    mid = np.interp(pts[:, 1].mean(), ys, np.arange(len(ys))).round().astype(int)
    if normal[[0, 2]] @ (pts.mean(0)[[0, 2]] - centres[mid]) < 0:
        normal = -normal
    return normal, np.cross(up, normal)


def _seam_extents(garment: GarmentMesh, panel: str, v: np.ndarray, ys: np.ndarray, centres: np.ndarray,
                  tangent: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where the stitched edges of ``panel`` (inseam, side seam, crotch) cross each height ``ys`` (r,), as
    positions along ``tangent`` from the leg's centre at that height: (lo (r,), hi (r,)) m, held constant
    past their ends.

    The edges rather than the vertices of one row: a row's vertices miss the corners of a curved or
    slanted hem (up to 4 cm of its width), and the two panels' arcs would overlap by as much at the
    hem and sew through each other. The stitched edges only: a curved hem crosses its lowest rows in a
    few cm (at its very bottom in one point), and an arc centred there turned those rows by up to 100
    degrees against the rows above, folding the hem over itself (a fifth of its triangles stretched or
    flipped, hundreds of crossings before the drape began)."""
    stitched = set(map(int, garment.seam_pairs.ravel()))
    chains = [garment.edge_vertices[(p, e)] for p, e in sorted(garment.edge_vertices) if p == panel]
    seams = [c for c in chains if any(int(i) in stitched for i in c[1:-1])] or chains
    y0, y1, t0, t1, which = [], [], [], [], []
    for k, chain in enumerate(seams):
        y, t = v[chain, 1], (v[chain][:, [0, 2]] - _at(ys, centres, v[chain, 1])) @ tangent[[0, 2]]
        y0.append(y[:-1]), y1.append(y[1:]), t0.append(t[:-1]), t1.append(t[1:]), which.append(np.full(len(y) - 1, k))
    y0, y1, t0, t1, which = (np.concatenate(a) for a in (y0, y1, t0, t1, which))
    lo, hi = np.full(len(ys), np.nan), np.full(len(ys), np.nan)
    level = np.abs(y1 - y0) <= 1e-12  # horizontal segments: both ends count
    for i, h in enumerate(ys):
        cross = (np.minimum(y0, y1) <= h + 1e-9) & (np.maximum(y0, y1) >= h - 1e-9)
        if len(np.unique(which[cross])) < min(2, len(seams)):  # a row between the seams' ends: held
            continue
        s, e = cross & ~level, cross & level
        f = np.clip((h - y0[s]) / (y1[s] - y0[s]), 0.0, 1.0)
        tc = np.concatenate([t0[s] + f * (t1[s] - t0[s]), t0[e], t1[e]])
        lo[i], hi[i] = tc.min(), tc.max()
    ok = ~np.isnan(lo)
    return np.interp(ys, ys[ok], lo[ok]), np.interp(ys, ys[ok], hi[ok])


def _clear_of_middle(centres: np.ndarray, radius: np.ndarray, cx: float, side: float, clearance: float
                     ) -> np.ndarray:
    """Leg centres (r, 2) (x, z) moved outwards along x until an arc of ``radius`` (r,) around them
    keeps ``clearance`` m off the body's middle (x = ``cx``), where the other leg's arc is."""
    out = centres.copy()
    out[:, 0] = cx + side * np.maximum(side * (centres[:, 0] - cx), radius + clearance)
    return out


def _roll_onto_arcs(xz: np.ndarray, y: np.ndarray, ys: np.ndarray, measured: np.ndarray, centres: np.ndarray,
                    radius: np.ndarray, frame: tuple[np.ndarray, np.ndarray], extent: tuple[np.ndarray, np.ndarray],
                    *, crotch_y: float, blend: float) -> np.ndarray:
    """One leg panel's vertices (k,) at flat positions ``xz`` (k, 2) and heights ``y`` (k,), rolled onto
    arcs of ``radius`` (r,) around ``centres`` (r, 2) -> new (x, z) (k, 2) m, blended in below the crotch.

    The angle of a vertex counts from the middle of the panel's ``extent`` (lo, hi), in the frame the
    extent was measured in (around the body's leg centres ``measured``), not around the moved centres:
    from those, both panels of a wide leg would turn towards the inseam by the move / radius (up to 20
    degrees), overlap there and sew through each other."""
    normal, tangent = frame
    lo, hi = extent
    c, r = _at(ys, centres, y), np.interp(y, ys, radius)  # (k, 2) leg centre (x, z), (k,) arc radius
    t = (xz - _at(ys, measured, y)) @ tangent[[0, 2]]
    angle = (t - np.interp(y, ys, 0.5 * (lo + hi))) / r  # (k,)
    arc = c + r[:, None] * (np.sin(angle)[:, None] * tangent[[0, 2]] + np.cos(angle)[:, None] * normal[[0, 2]])
    w = np.clip((crotch_y - y) / blend, 0.0, 1.0)
    w = (w * w * (3.0 - 2.0 * w))[:, None]  # smoothstep: no kink where the wrap starts
    return (1.0 - w) * xz + w * arc


def wrap_leg_panels(garment: GarmentMesh, body_vertices: np.ndarray, crotch_y: float, *, blend: float = 0.25,
                    clearance: float = 0.02, row: float = 0.02, knee_y: float | None = None,
                    ankle_y: float | None = None,
                    shorts_above_knee: float = 0.10) -> GarmentMesh:
    """The leg panels of trousers curved around the body's legs (a new GarmentMesh; ``garment`` itself
    when it has no trouser legs). ``body_vertices`` (n, 3) m; heights ``crotch_y``, ``knee_y`` m; the
    arcs, their ``clearance``, the ``row`` height and the ``blend`` as in the module's docstring."""
    tubes = leg_tubes(garment, crotch_y)
    if not tubes:
        return garment
    v = garment.vertices.copy()
    cx = 0.5 * float(body_vertices[:, 0].min() + body_vertices[:, 0].max())
    for tube in tubes:
        masks = [garment.vertex_panel == p for p in tube]
        legs = [m & (v[:, 1] < crotch_y) for m in masks]
        side = _leg_side(v, legs, cx)
        if side == 0:
            continue
        low = min(float(v[m, 1].min()) for m in legs)
        if knee_y is not None and low > knee_y + shorts_above_knee:
            continue
        ys = np.arange(low, crotch_y + row, row)
        at = ys if ankle_y is None else np.maximum(ys, ankle_y)  # below the ankle the leg, not the foot
        measured, radii = _leg_sections(body_vertices, at, side, cx, 0.5 * row)
        frames = [_panel_frame(v[m], ys, measured) for m in masks]
        extents = [_seam_extents(garment, garment.panel_names[panel], v, ys, measured, tangent)
                   for panel, (_, tangent) in zip(tube, frames)]
        width = sum(hi - lo for lo, hi in extents)
        radius = np.maximum((width + 2.0 * clearance) / (2.0 * np.pi), radii + clearance)  # (r,)
        centres = _clear_of_middle(measured, radius, cx, side, clearance)
        for leg, frame, extent in zip(legs, frames, extents):
            xz = _roll_onto_arcs(v[leg][:, [0, 2]], v[leg, 1], ys, measured, centres, radius, frame, extent,
                                 crotch_y=crotch_y, blend=blend)
            v[leg, 0], v[leg, 2] = xz[:, 0], xz[:, 1]
    return replace(garment, vertices=v)

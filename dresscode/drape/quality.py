"""Quality gates of a drape and the reasons a drape fails.

Every draped garment gets ``DrapeStats`` (written to ``stats.json``): the seam gap the weld had to
close, the share of vertices inside the body, self-collisions, edge stretch, NaN/explosion, seconds.
``classify`` names the first gate that failed, as a ``FailureReason``; a failed drape is retried
once with safer settings (see ``dresscode.drape.run``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from enum import Enum

import numpy as np

from dresscode.errors import DressCodeError

__all__ = ["DrapeError", "DrapeStats", "FailureReason", "classify", "count_self_intersections", "describe",
           "edge_stretch", "gather_allowance", "knot_bound", "knot_density", "seams_open", "self_intersections",
           "signed_distances"]


class FailureReason(str, Enum):
    """Why a drape failed (the batch's quarantine reason)."""

    PATTERN = "pattern"              # the pattern cannot be sewn (missing or doubly stitched edge, no panels)
    MESHING = "meshing"              # Triangle could not mesh a panel outline
    NAN = "nan"                      # non-finite positions
    EXPLOSION = "explosion"          # particles flew off (speed or extent past the bounds)
    SEAM_OPEN = "seam_open"          # stitched pairs still apart when the weld came
    PENETRATION = "penetration"      # too many vertices inside the body
    STRETCH = "stretch"              # an edge stretched past the bound (torn or caught)
    SELF_COLLISION = "self_collision"  # too many intersecting triangle pairs
    KNOT = "knot"                    # intersecting cloth crowded into one place (a crumpled knot)
    SLIPPED = "slipped"              # the garment slid down the body (a skirt off the hips)
    HANG = "hang"                    # the hem is far above where the cloth hangs (rode up, sticks out)
    DISPLACED = "displaced"          # the top fell below what holds it up (the bust line, the hips)
    SOLVER = "solver"                # the simulation raised


class DrapeError(DressCodeError):
    """A drape that cannot go on, with its ``reason`` (a :class:`FailureReason`)."""

    def __init__(self, message: str, *, reason: FailureReason):
        self.reason = FailureReason(reason)
        super().__init__(message)


@dataclass
class DrapeStats:
    """The gates of one drape (lengths in mm, times in s); JSON-ready through ``to_dict``."""

    ok: bool = False
    reason: str | None = None                 # FailureReason value of the first failed gate
    message: str = ""
    seam_gap_mm: float = float("nan")         # max seam-pair distance when welded, corners aside (0 after)
    seam_gap_p95_mm: float = float("nan")
    junction_gap_mm: float = float("nan")     # max distance at corners (seam ends, junctions) and heavy gathers
    # the gates' measures: per pair the gap past its gather allowance (gather_allowance; 0 on plain seams)
    seam_excess_mm: float = float("nan")      # max over pairs, corners aside, of gap - allowance (>= 0)
    seam_excess_p95_mm: float = float("nan")  # its 95th percentile
    gather_allowance_mm: float = float("nan")  # the allowance at the pair of seam_excess_mm
    junction_excess_mm: float = float("nan")  # max gap - allowance at corners and heavy gathers
    final_seam_gap_mm: float = float("nan")   # max stitched-pair distance in the exported mesh
    inside_share: float = float("nan")        # share of vertices deeper than inside_depth_mm in the body
    max_depth_mm: float = float("nan")        # deepest vertex inside the body
    layer_inside_share: float = 0.0           # share of particles behind an inner garment (layering)
    self_collisions: int = -1                 # intersecting non-adjacent triangle pairs
    knot_triangles: int = -1                  # most intersecting triangles within knot_radius_cm of one (knot_density)
    hang_p10: float = float("nan")            # 10th percentile of the hem's hang ratio (dresscode.drape.hang)
    top_above_cm: float = float("nan")        # the supporting panels' top over the bust (tops) or hip line (skirts)
    support_line: str = ""                    # which of the two: "bust" or "hips"
    drop_mm: float = float("nan")             # how far the garment's top (95th percentile of height) sank after the weld
    sew_p99_stretch: float = float("nan")     # p99 edge stretch in the panels when the sewing stopped (before the weld)
    max_stretch: float = float("nan")         # max over edges of length / flat length - 1 (junction zones aside)
    junction_stretch: float = float("nan")    # ... over the edges within one edge length of a 3+ panel junction
    p99_stretch: float = float("nan")
    finite: bool = True
    max_speed: float = float("nan")           # m/s at the end
    rms_speed: float = float("nan")
    converged: bool = False                   # the kinetic-energy test stopped the drape
    simulated_seconds: float = 0.0
    seconds: float = 0.0                      # wall clock, meshing to gates
    sew_seconds: float = 0.0                  # simulated seconds of sewing before the weld
    particles: int = 0
    triangles: int = 0
    attempts: int = 1
    retried_because: str | None = None
    device: str = ""
    timings: dict = field(default_factory=dict)  # wall seconds per stage

    def to_dict(self) -> dict:
        out = asdict(self)
        for k, v in out.items():
            if isinstance(v, float) and not np.isfinite(v):
                out[k] = None
        return out


# --- pure measures -------------------------------------------------------------------------------

def gather_allowance(ratio: np.ndarray, spacing_mm: np.ndarray) -> np.ndarray:
    """The seam gap (k,) mm that a gather leaves at the weld: the sagitta of its buckled excess cloth.

    ratio (k,) >= 1: longer / shorter stitched edge length; spacing_mm (k,): the spacing s of the pair
    points along the shorter edge. Between two pair points the longer edge carries e = (r - 1) s of
    excess cloth over the span s, which must buckle out of the seam line. Approximated as a circular
    arc of length s + e on the chord s (half-angle t, radius R): s = 2 R sin t and s + e = 2 R t, so
    e = 2 R (t - sin t) ~ R t^3 / 3 and, with R ~ s / (2 t), t^2 ~ 6 e / s; the sagitta
    h = R (1 - cos t) ~ R t^2 / 2 = s t / 4 = sqrt(3 s e / 8). This small-e form is under the exact
    arc by 1.5 % at e = s / 10 and 3.5 % at e = s / 4 (r = 1.25); past e = 0.57 s (a semicircle) no
    single arc can take the excess. 0 for r = 1."""
    spacing_mm = np.asarray(spacing_mm, float)
    excess = np.maximum(np.asarray(ratio, float) - 1.0, 0.0) * spacing_mm
    return np.sqrt(3.0 * spacing_mm * excess / 8.0)


def edge_stretch(positions: np.ndarray, edges: np.ndarray, rest_lengths: np.ndarray) -> np.ndarray:
    """Per-edge stretch (e,) = length / rest length - 1; positions (n, 3), edges (e, 2), rest (e,)."""
    length = np.linalg.norm(positions[edges[:, 0]] - positions[edges[:, 1]], axis=1)
    return length / np.maximum(rest_lengths, 1e-12) - 1.0


def signed_distances(points: np.ndarray, collider, *, device: str = "cpu", max_dist: float = 1.0) -> np.ndarray:
    """Signed distance (m, negative inside) of points (n, 3) to a collider mesh, clamped to max_dist."""
    import warp as wp

    from dresscode.drape import cloth_kernels as k

    mesh = wp.Mesh(points=wp.array(collider.vertices.astype(np.float32), dtype=wp.vec3, device=device),
                   indices=wp.array(collider.faces.astype(np.int32).ravel(), dtype=int, device=device))
    pts = wp.array(np.asarray(points, np.float32), dtype=wp.vec3, device=device)
    out = wp.zeros(len(points), dtype=float, device=device)
    wp.launch(k.signed_distances, dim=len(points), device=device,
              inputs=[mesh.id, k.SIGN_PARITY if collider.watertight else k.SIGN_NORMAL, max_dist, pts, out])
    return out.numpy().astype(np.float64)


def count_self_intersections(points: np.ndarray, faces: np.ndarray, *, device: str = "cpu") -> int:
    """Pairs of triangles (m, 3) over points (n, 3) that share no vertex and intersect."""
    return self_intersections(points, faces, device=device)[0]


def self_intersections(points: np.ndarray, faces: np.ndarray, *, device: str = "cpu") -> tuple[int, np.ndarray]:
    """(pairs of triangles that share no vertex and intersect, (m,) bool: the triangles in one or more)."""
    import warp as wp

    from dresscode.drape import cloth_kernels as k

    pts = wp.array(np.asarray(points, np.float32), dtype=wp.vec3, device=device)
    mesh = wp.Mesh(points=pts, indices=wp.array(faces.astype(np.int32).ravel(), dtype=int, device=device))
    tri = wp.array(faces.astype(np.int32), dtype=wp.vec3i, device=device)
    count = wp.zeros(1, dtype=int, device=device)
    hits = wp.zeros(len(faces), dtype=int, device=device)
    wp.launch(k.count_triangle_intersections, dim=len(faces), inputs=[mesh.id, pts, tri, count, hits], device=device)
    return int(count.numpy()[0]), hits.numpy() > 0


def knot_density(points: np.ndarray, faces: np.ndarray, hit: np.ndarray, radius_m: float) -> int:
    """The most intersecting triangles (``hit``, from ``self_intersections``) whose centroids lie
    within ``radius_m`` of one of them: how much cloth passes through cloth in one place."""
    if not hit.any():
        return 0
    from scipy.spatial import cKDTree

    centroids = np.asarray(points, float)[faces[hit]].mean(axis=1)
    tree = cKDTree(centroids)
    return int(max(len(n) for n in tree.query_ball_point(centroids, radius_m)))


def knot_bound(edge_cm: float, radius_cm: float) -> int:
    """Twice the triangles of one layer of cloth in a disc of ``radius_cm`` at the mesh's ``edge_cm``
    (equilateral triangles, area sqrt(3) / 4 e^2): 90 at 2 cm edges and 5 cm. Two layers cross along a
    line, which marks the triangles of both along it: about 2 x 2 x (2 r / e) = 20 for one fold across
    the disc. As many marked triangles as two whole layers of the disc hold takes cloth folded through
    itself again and again in one place: a knot."""
    return int(2 * np.pi * radius_cm ** 2 / (np.sqrt(3.0) / 4.0 * edge_cm ** 2))


def describe(stats: DrapeStats, config, reason: FailureReason) -> str:
    """A one-line account of why ``stats`` failed ``reason``."""
    text = {
        FailureReason.NAN: "non-finite positions",
        FailureReason.EXPLOSION: f"max speed {stats.max_speed:.2f} m/s > {config.max_speed}",
        FailureReason.SEAM_OPEN: (f"seam gap at the weld past the gather allowance: max {stats.seam_excess_mm:.1f} mm "
                                  f"(allowance there {stats.gather_allowance_mm:.1f} mm), p95 "
                                  f"{stats.seam_excess_p95_mm:.1f} mm, corners and heavy gathers "
                                  f"{stats.junction_excess_mm:.1f} mm (bounds {config.max_seam_gap_mm}, "
                                  f"{config.max_seam_gap_p95_mm}, {config.max_junction_gap_mm} mm; raw gaps "
                                  f"{stats.seam_gap_mm:.1f}, {stats.seam_gap_p95_mm:.1f}, "
                                  f"{stats.junction_gap_mm:.1f} mm)"),
        FailureReason.PENETRATION: (f"{100 * stats.inside_share:.2f}% of vertices > {config.inside_depth_mm} mm "
                                    f"inside the body, {100 * stats.layer_inside_share:.2f}% behind inner layers "
                                    f"(max {config.max_inside_share:.0%})"),
        FailureReason.STRETCH: (f"edge stretch max {stats.max_stretch:.0%}, p99 {stats.p99_stretch:.0%}, at "
                                f"junctions {stats.junction_stretch:.0%} (bounds {config.max_stretch:.0%}, "
                                f"{config.max_p99_stretch:.0%}, {config.max_junction_stretch:.0%})"),
        FailureReason.SELF_COLLISION: f"{stats.self_collisions} self-intersecting triangle pairs",
        FailureReason.KNOT: (f"{stats.knot_triangles} intersecting triangles within {config.knot_radius_cm:g} cm "
                             f"of one (max {knot_bound(config.edge_cm, config.knot_radius_cm)}): the cloth is "
                             "crumpled into a knot"),
        FailureReason.SLIPPED: f"the garment's top sank {stats.drop_mm:.0f} mm (max {config.max_drop_mm:.0f} mm)",
        FailureReason.HANG: (f"the hem comes down {stats.hang_p10:.0%} of the length it hangs (p10, min "
                             f"{config.min_hang_ratio:.0%}): it rode up or sticks out"),
        FailureReason.DISPLACED: (f"the garment's top ended {-stats.top_above_cm:.0f} cm below the "
                                  f"{stats.support_line or 'support'} line: it fell off what holds it up"),
    }
    line = text.get(reason, reason.value)
    if reason is FailureReason.SEAM_OPEN and stats.sew_p99_stretch > config.max_p99_stretch:
        line += (f"; the panels are stretched {stats.sew_p99_stretch:.0%} (p99, before the weld) with the seam still "
                 "open: the garment is too small for the body")
    return line


def seams_open(stats: DrapeStats, config) -> bool:
    """Did the sewing leave a seam gap, past its gather allowance, beyond the weld's bounds (``config``:
    a DrapeConfig)?"""
    return not (stats.seam_excess_mm <= config.max_seam_gap_mm
                and stats.seam_excess_p95_mm <= config.max_seam_gap_p95_mm
                and stats.junction_excess_mm <= config.max_junction_gap_mm)


def classify(stats: DrapeStats, config) -> FailureReason | None:
    """The first gate ``stats`` fails under ``config`` (a DrapeConfig), or None when all pass."""
    if not stats.finite:
        return FailureReason.NAN
    if not (stats.max_speed <= config.max_speed):
        return FailureReason.EXPLOSION
    if seams_open(stats, config):
        return FailureReason.SEAM_OPEN
    if not (stats.inside_share <= config.max_inside_share and stats.layer_inside_share <= config.max_inside_share):
        return FailureReason.PENETRATION
    if not (stats.max_stretch <= config.max_stretch and stats.p99_stretch <= config.max_p99_stretch
            and not stats.junction_stretch > config.max_junction_stretch):  # NaN: no junction
        return FailureReason.STRETCH
    if stats.self_collisions > config.max_self_collisions:
        return FailureReason.SELF_COLLISION
    if stats.knot_triangles > knot_bound(config.edge_cm, config.knot_radius_cm):
        return FailureReason.KNOT
    if not (stats.drop_mm <= config.max_drop_mm):
        return FailureReason.SLIPPED
    if stats.hang_p10 < config.min_hang_ratio:  # NaN (no hanging panel): nothing to judge
        return FailureReason.HANG
    if stats.top_above_cm < 0.0:  # NaN (no bodice or lower panel): nothing to judge
        return FailureReason.DISPLACED
    return None

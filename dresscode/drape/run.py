"""One drape, start to end: mesh, sew (springs, gravity off), weld, drape to rest, gates, retry.

    result = drape_pattern(load_pattern("tee.json"), default_body())
    result.stats.ok, result.stats.seam_gap_mm       # the gates (stats.json)
    result.vertices                                  # (n, 3) m, per panel vertex (UV seams kept)
    write_garment(result, "out/tee")                 # garment.glb, garment.obj/.mtl, stats.json

A drape that fails a gate (or raises) is classified and retried once with ``safer(config)``.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from dresscode.drape import quality as q
from dresscode.drape.config import DrapeConfig, safer
from dresscode.drape.mesh import GarmentMesh, mesh_pattern
from dresscode.drape.hang import hang_ratios, hanging_panels, support, top_above_cm
from dresscode.drape.quality import DrapeError, DrapeStats, FailureReason
from dresscode.drape.solver import ClothSolver, Collider, resolve_device
from dresscode.drape.trousers import wrap_leg_panels

log = logging.getLogger(__name__)

__all__ = ["DrapeResult", "drape_garment", "drape_pattern", "layer_inside_share", "measure", "measure_seams",
           "seam_gaps", "waist_particles"]


@dataclass(eq=False)
class DrapeResult:
    """A draped garment: its mesh, the final particle positions (m), the gates and the config used."""

    garment: GarmentMesh
    particles: np.ndarray  # (p, 3) float64 m, welded particles
    stats: DrapeStats
    config: DrapeConfig
    body: object = None  # the Body it was draped on (for export), or None
    layers: tuple[str, ...] = field(default=())  # names of inner garments it was draped over

    @property
    def vertices(self) -> np.ndarray:
        """(n, 3) float64 m: positions of the (unwelded) mesh vertices."""
        return self.garment.positions_of(self.particles)

    def to_trimesh(self):
        """The draped garment as one ``trimesh.Trimesh`` with panel UVs (unwelded vertices)."""
        from dresscode.drape.export import garment_trimesh

        return garment_trimesh(self)


def seam_gaps(garment: GarmentMesh, vertex_positions: np.ndarray) -> np.ndarray:
    """(k,) distance (m) between the vertices of every stitched pair."""
    p = garment.seam_pairs
    return np.linalg.norm(vertex_positions[p[:, 0]] - vertex_positions[p[:, 1]], axis=1)


def measure_seams(garment: GarmentMesh, vertex_positions: np.ndarray, stats: DrapeStats) -> DrapeStats:
    """Fill the seam fields of ``stats`` from the vertex positions (n, 3) m at the weld: the raw gaps
    and, for the gates, each pair's gap past its gather allowance (``garment.seam_allowance_mm``)."""
    gaps, junction = seam_gaps(garment, vertex_positions) * 1e3, garment.seam_junction
    simple = ~junction
    stats.seam_gap_mm = float(gaps[simple].max(initial=0.0))
    stats.seam_gap_p95_mm = float(np.percentile(gaps[simple], 95)) if simple.any() else 0.0
    stats.junction_gap_mm = float(gaps[junction].max(initial=0.0))
    allowance = garment.seam_allowance_mm
    excess = np.maximum(gaps - allowance, 0.0)  # (k,) mm: what the weld closed beyond the gather's buckle
    worst = int(np.argmax(np.where(simple, excess, -1.0))) if simple.any() else None
    stats.seam_excess_mm = float(excess[worst]) if worst is not None else 0.0
    stats.seam_excess_p95_mm = float(np.percentile(excess[simple], 95)) if simple.any() else 0.0
    stats.gather_allowance_mm = float(allowance[worst]) if worst is not None else 0.0
    stats.junction_excess_mm = float(excess[junction].max(initial=0.0))
    return stats


def waist_particles(garment: GarmentMesh, particles: np.ndarray, waist_y: float, *, band: float = 0.06) -> np.ndarray:
    """Particles on free (unstitched) panel edges that run along the waist: every vertex of the edge
    within ``band`` m of ``waist_y`` and the edge at the garment's top. Empty for tops and dresses."""
    stitched = set(map(int, garment.seam_pairs.ravel()))
    top = particles[:, 1].max()
    out = []
    for verts in garment.edge_vertices.values():
        y = particles[garment.weld[verts], 1]
        free = not any(int(v) in stitched for v in verts[1:-1])
        if free and len(verts) > 2 and np.all(np.abs(y - waist_y) < band) and top - y.max() < 0.03:
            out.append(garment.weld[verts])
    return np.unique(np.concatenate(out)) if out else np.zeros(0, np.int64)


def _check_finite(x: np.ndarray, v: np.ndarray, config: DrapeConfig, stage: str) -> None:
    if not (np.isfinite(x).all() and np.isfinite(v).all()):
        raise DrapeError(f"{stage}: non-finite positions", reason=FailureReason.NAN)
    speed = float(np.linalg.norm(v, axis=1).max())
    if speed > config.max_speed or np.abs(x).max() > 10.0:
        raise DrapeError(f"{stage}: exploded (max speed {speed:.1f} m/s)", reason=FailureReason.EXPLOSION)


def _sew(garment: GarmentMesh, config: DrapeConfig, colliders, device: str, stats: DrapeStats) -> np.ndarray:
    """Close the seams: springs over stitched pairs, rest length ramped to 0, gravity off.

    Holds after the ramp until every seam pair (junctions aside) is within ``weld_gap_mm`` or the
    gap stops closing. Returns the vertex positions (n, 3) at the weld."""
    solver = ClothSolver(garment, config, colliders, device=device, welded=False, self_contact=False,
                         substeps=config.sew_substeps, iterations=config.sew_iterations, body_mu=config.sew_mu,
                         damping=config.sew_damping)
    solver.set_gravity(False)
    solver.capture()
    ramp = max(1, int(round(config.sew_seconds * config.fps)))
    hold = int(round(config.sew_hold_seconds * config.fps))
    simple = ~garment.seam_junction
    history: list[float] = []  # simple-seam max gap (mm) every 3 frames of the hold
    for frame in range(ramp + hold):
        solver.set_sew_scale(1.0 - (frame + 1) / ramp)
        solver.step()
        if frame % 6 == 5:
            _check_finite(solver.positions(), solver.velocities(), config, "sewing")
        if frame + 1 >= ramp and (frame + 1 - ramp) % 3 == 0:
            history.append(seam_gaps(garment, solver.positions())[simple].max(initial=0.0) * 1e3)
            stalled = len(history) > 3 and history[-1] > 0.97 * history[-4]  # < 3 % closer in 9 frames
            if history[-1] <= config.weld_gap_mm or stalled:
                break
    x = solver.positions()
    _check_finite(x, solver.velocities(), config, "sewing")
    stats.sew_seconds = (frame + 1) / config.fps
    return x


def drape_garment(garment: GarmentMesh, colliders: Sequence[Collider], config: DrapeConfig, *,
                  device: str = "cpu", waist_y: float | None = None,
                  progress: Callable[[str, float], None] | None = None) -> tuple[np.ndarray, DrapeStats]:
    """One attempt: sew, weld, drape to rest, measure. Returns (particles (p, 3) m, stats).

    Raises DrapeError on NaN or an explosion; the gates are measured, not enforced, here."""
    stats = DrapeStats(device=device, particles=garment.particle_count, triangles=len(garment.welded_faces))
    t0 = time.perf_counter()
    x_sewn = _sew(garment, config, colliders, device, stats)
    t1 = time.perf_counter()
    measure_seams(garment, x_sewn, stats)
    stats.sew_p99_stretch = float(np.percentile(q.edge_stretch(x_sewn, garment.edges, garment.edge_rest_lengths), 99))
    count = garment.particle_count
    start = np.zeros((count, 3))  # each welded particle starts at the mean of the vertices it merges
    np.add.at(start, garment.weld, x_sewn)
    start /= np.bincount(garment.weld, minlength=count)[:, None]
    if q.seams_open(stats, config):
        # a seam the sewing could not close fails its gate whatever the drape does; draping a weld
        # across a gap of centimetres only costs minutes (a jumpsuit: 10 min on one core, two attempts)
        stats.max_speed = stats.rms_speed = stats.drop_mm = 0.0
        stats.simulated_seconds = stats.sew_seconds
        stats.timings = {"sew": round(t1 - t0, 3)}
        return start, stats
    pinned = None
    if config.attach_waist and waist_y is not None:
        pinned = waist_particles(garment, start, waist_y)
    solver = ClothSolver(garment, config, list(colliders), device=device, welded=True, positions=start, pinned=pinned)
    solver.set_gravity(True)
    solver.capture()
    t2 = time.perf_counter()
    frames = max(1, int(round(config.drape_seconds * config.fps)))
    settle = int(round(config.settle_min_seconds * config.fps))
    calm = 0
    for frame in range(frames):
        solver.step()
        if frame % 2 == 1 or frame == frames - 1:
            x, v = solver.positions(), solver.velocities()
            _check_finite(x, v, config, "draping")
            speed = np.linalg.norm(v, axis=1)
            calm = calm + 2 if np.sqrt((speed ** 2).mean()) < config.rest_speed else 0
            if progress is not None:
                progress("drape", (frame + 1) / frames)
            if frame >= settle and calm >= config.rest_frames:
                stats.converged = True
                break
    x, v = solver.positions(), solver.velocities()
    _check_finite(x, v, config, "draping")
    stats.drop_mm = float(np.percentile(start[:, 1], 95) - np.percentile(x[:, 1], 95)) * 1e3
    speed = np.linalg.norm(v, axis=1)
    stats.max_speed, stats.rms_speed = float(speed.max()), float(np.sqrt((speed ** 2).mean()))
    stats.simulated_seconds = stats.sew_seconds + (frame + 1) / config.fps
    t3 = time.perf_counter()
    stats.timings = {"sew": round(t1 - t0, 3), "weld_build": round(t2 - t1, 3), "drape": round(t3 - t2, 3)}
    return x, stats


def layer_inside_share(particles: np.ndarray, layers: Sequence[Collider], *, depth: float, device: str = "cpu",
                       band: float = 0.01) -> float:
    """Share of particles behind an inner layer (an open collider) by more than ``depth`` m.
    Open-mesh sides mean something only near the surface: points within ``band`` m count."""
    behind = np.zeros(len(particles), bool)
    for col in layers:
        d = q.signed_distances(particles, col, device=device, max_dist=band)
        behind |= (d < -depth) & (d > -band)
    return float(behind.mean()) if len(particles) else 0.0


def measure(garment: GarmentMesh, particles: np.ndarray, body_collider: Collider | None, stats: DrapeStats,
            config: DrapeConfig, device: str, layers: Sequence[Collider] = (),
            hanging: tuple[str, ...] = (), held: tuple[tuple[str, ...], float, str] | None = None) -> DrapeStats:
    """Fill the gates of ``stats`` from the final particle positions (``layers``: inner garments;
    ``hanging``: the panels the hang gate reads, ``dresscode.drape.hang.hanging_panels``; ``held``: what the
    displacement gate reads, ``dresscode.drape.hang.support``)."""
    verts = garment.positions_of(particles)
    ratios = hang_ratios(garment, verts, hanging)
    stats.hang_p10 = float(np.percentile(ratios, 10)) if len(ratios) else float("nan")
    if held is not None:
        stats.top_above_cm, stats.support_line = top_above_cm(garment, verts, held[0], held[1]), held[2]
    gaps = seam_gaps(garment, verts)
    stats.final_seam_gap_mm = float(gaps.max() * 1e3) if len(gaps) else 0.0
    stats.finite = bool(np.isfinite(particles).all())
    stretch = q.edge_stretch(verts, garment.edges, garment.edge_rest_lengths)
    zone = garment.junction_edges(config.edge_cm)
    stats.max_stretch, stats.p99_stretch = float(stretch[~zone].max(initial=0.0)), float(np.percentile(stretch, 99))
    stats.junction_stretch = float(stretch[zone].max()) if zone.any() else float("nan")
    if body_collider is not None:
        depth = -q.signed_distances(particles, body_collider, device=device)
        stats.inside_share = float((depth > config.inside_depth_mm * 1e-3).mean())
        stats.max_depth_mm = float(max(depth.max(), 0.0) * 1e3)
    stats.self_collisions, hit = q.self_intersections(particles, garment.welded_faces, device=device)
    stats.knot_triangles = q.knot_density(particles, garment.welded_faces, hit, config.knot_radius_cm / 100.0)
    stats.layer_inside_share = layer_inside_share(particles, layers, depth=config.inside_depth_mm * 1e-3, device=device)
    return stats


def drape_pattern(pattern, body=None, *, config: DrapeConfig | None = None, device: str | None = None,
                  colliders: Sequence[Collider] | None = None, retry: bool = True,
                  progress: Callable[[str, float], None] | None = None) -> DrapeResult:
    """Drape a sewing pattern on ``body`` (default: the project's body) among ``colliders``
    (default: the body alone; layering passes the body plus the inner garments)."""
    if body is None:
        from dresscode.body import default_body

        body = default_body()
    config = config or DrapeConfig()
    device = resolve_device(device)
    started = time.perf_counter()
    garment = mesh_pattern(pattern, edge_cm=config.edge_cm, min_angle_deg=config.min_angle_deg,
                           uv_tile_cm=config.uv_tile_cm)
    crotch = body.landmarks.get("crotch") if hasattr(body, "landmarks") else None
    if config.wrap_legs and crotch is not None:
        knees = [body.landmarks[k][1] for k in ("knee_left", "knee_right") if k in body.landmarks]
        ankles = [body.landmarks[k][1] for k in ("ankle_left", "ankle_right") if k in body.landmarks]
        garment = wrap_leg_panels(garment, np.asarray(body.vertices, float), float(crotch[1]),
                                  knee_y=float(max(knees)) if knees else None,
                                  ankle_y=float(max(ankles)) if ankles else None)
    body_collider = Collider.of_body(body)
    colliders = list(colliders) if colliders is not None else [body_collider]
    hanging = hanging_panels(pattern, body)
    held = support(pattern, body)
    waist = body.landmarks.get("waist") if hasattr(body, "landmarks") else None
    attempts, first_reason, used = [config, safer(config)] if retry else [config], None, config
    for attempt, cfg in enumerate(attempts, start=1):
        used = cfg
        try:
            particles, stats = drape_garment(garment, colliders, cfg, device=device, progress=progress,
                                             waist_y=None if waist is None else float(waist[1]))
            measure(garment, particles, body_collider, stats, cfg, device,
                    layers=[c for c in colliders if not c.watertight], hanging=hanging, held=held)
            reason = q.classify(stats, cfg)
            message = "" if reason is None else q.describe(stats, cfg, reason)
        except Exception as err:  # noqa: BLE001 -- NaN, explosion, or the solver raised: classify, retry once
            reason = err.reason if isinstance(err, DrapeError) else FailureReason.SOLVER
            particles, message = garment.vertices_as_particles(), f"{type(err).__name__}: {err}"
            stats = DrapeStats(device=device, particles=garment.particle_count,
                               triangles=len(garment.welded_faces), finite=reason is not FailureReason.NAN)
        stats.attempts, stats.retried_because = attempt, first_reason
        stats.ok, stats.reason, stats.message = reason is None, None if reason is None else reason.value, message
        if reason is None:
            break
        log.warning("%s: drape attempt %d failed (%s): %s", pattern.name, attempt, reason.value, message)
        first_reason = first_reason or reason.value
    stats.seconds = round(time.perf_counter() - started, 3)
    return DrapeResult(garment=garment, particles=particles, stats=stats, config=used, body=body)

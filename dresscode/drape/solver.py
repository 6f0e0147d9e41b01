"""The cloth solver: newton's VBD on a garment mesh, colliding with the body (and inner layers).

``ClothSolver`` builds the newton model in ``__init__`` (particles, FEM triangles whose rest shape is
the FLAT panel, bending hinges, seam springs while sewing, collider meshes), substeps in
``simulate()`` and replays a CUDA graph of one frame in ``step()``. Its own kernels
(:mod:`dresscode.drape.cloth_kernels`) ramp the seam springs, damp, and push particles out of the
colliders. With ``adaptive_init`` it runs the SolverVBD subclass of
:mod:`dresscode.drape.newton_private`, the one module that touches newton's private API. Same code
on warp's CPU backend and on CUDA.

Two models make one drape (see :mod:`dresscode.drape.run`): panels apart with seam springs whose
rest length ramps to zero (gravity off), then the stitched pairs welded into single particles.
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from dresscode.drape.config import DrapeConfig
from dresscode.drape.mesh import GarmentMesh
from dresscode.drape.newton_private import solver_vbd_adaptive

__all__ = ["ClothSolver", "Collider", "flat_rest_frames", "resolve_device"]


NO_DRIVER = "Could not find or load the NVIDIA CUDA driver"  # warp's line on every machine without CUDA


@contextlib.contextmanager
def _without_no_driver_line():
    """Drop warp's native "no CUDA driver" line (C code writes it to fd 2 as the library loads, once per
    process: every worker of a CPU batch printed it); anything else written meanwhile is passed on."""
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as captured:
        os.dup2(captured.fileno(), 2)
        try:
            yield
        finally:
            sys.stderr.flush()
            os.dup2(saved, 2)
            os.close(saved)
            captured.seek(0)
            text = captured.read().decode("utf-8", "replace")
            sys.stderr.write("".join(line for line in text.splitlines(keepends=True) if NO_DRIVER not in line))


@lru_cache(maxsize=1)
def _warp():
    """Import warp (and newton) on first use; a clear message when the [gpu] extra is missing."""
    with _without_no_driver_line():
        try:
            import warp as wp

            import newton  # noqa: F401
        except ImportError as err:  # pragma: no cover - depends on the environment
            raise ImportError("draping needs warp-lang and newton: pip install 'dresscode[gpu]'") from err
        # compiled kernels are kept between runs: in $DRESSCODE_KERNEL_CACHE when set, else warp's own
        # cache ($WARP_CACHE_PATH, default ~/.cache/warp/VERSION); an empty one costs a minute or more
        if os.environ.get("DRESSCODE_KERNEL_CACHE"):
            wp.config.kernel_cache_dir = os.environ["DRESSCODE_KERNEL_CACHE"]
        # module loads and compiles are info messages: a drape prints its own progress and verdict
        if hasattr(wp.config, "log_level"):  # warp >= 1.20; older releases had a quiet flag
            wp.config.log_level = wp.LOG_WARNING
        else:
            wp.config.quiet = True
        wp.init()
    return wp


def resolve_device(device: str | None = None) -> str:
    """"cpu", "cuda", "cuda:N", or None/"auto" (CUDA when present) -> a warp device name."""
    wp = _warp()
    if device in (None, "auto"):
        return "cuda:0" if wp.get_cuda_device_count() > 0 else "cpu"
    if device.startswith("cuda") and wp.get_cuda_device_count() == 0:
        raise RuntimeError(f"device {device!r} asked for, but warp sees no CUDA device")
    return "cuda:0" if device == "cuda" else device


@dataclass(frozen=True, eq=False)
class Collider:
    """A static collision mesh in metres: the body (watertight) or a draped inner garment (open)."""

    vertices: np.ndarray  # (n, 3) float64 m
    faces: np.ndarray  # (m, 3) int64, counter-clockwise seen from outside
    watertight: bool = True
    name: str = "body"

    @classmethod
    def of_body(cls, body) -> "Collider":
        return cls(np.asarray(body.vertices, float), np.asarray(body.faces, np.int64), True, "body")


def flat_rest_frames(rest_cm: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rest matrices of triangles from panel 2D coordinates, as newton stores them.

    rest_cm (n, 2) cm, faces (m, 3) counter-clockwise -> (inverse rest bases (m, 2, 2), areas (m,) m^2).
    The basis is the triangle's edges in its own orthonormal frame (first axis along edge 0-1)."""
    r = rest_cm / 100.0
    qp, rp = r[faces[:, 1]] - r[faces[:, 0]], r[faces[:, 2]] - r[faces[:, 0]]  # (m, 2)
    lq = np.maximum(np.linalg.norm(qp, axis=1), 1e-12)
    e1 = qp / lq[:, None]
    e2 = np.stack([-e1[:, 1], e1[:, 0]], axis=1)
    basis = np.empty((len(faces), 2, 2))
    basis[:, 0, 0], basis[:, 0, 1] = lq, (e1 * rp).sum(1)
    basis[:, 1, 0], basis[:, 1, 1] = 0.0, (e2 * rp).sum(1)
    areas = 0.5 * np.linalg.det(basis)
    bad = areas <= 1e-14
    basis[bad] = np.eye(2)
    return np.linalg.inv(basis), np.maximum(areas, 0.0)


class ClothSolver:
    """newton VBD cloth of a ``GarmentMesh`` among ``colliders``, sewn (springs) or welded."""

    def __init__(self, garment: GarmentMesh, config: DrapeConfig, colliders: list[Collider], *,
                 device: str = "cpu", welded: bool = False, positions: np.ndarray | None = None,
                 velocities: np.ndarray | None = None, pinned: np.ndarray | None = None,
                 self_contact: bool | None = None, substeps: int | None = None, iterations: int | None = None,
                 body_mu: float | None = None, damping: float | None = None):
        wp = _warp()
        import newton

        self.wp, self.newton = wp, newton
        self.garment, self.config, self.device, self.welded = garment, config, device, welded
        self.substeps = substeps or config.substeps
        self.dt = 1.0 / (config.fps * self.substeps)
        if welded:
            faces, source = garment.welded_faces, garment.faces[garment.kept_faces]
            count = garment.particle_count
            positions = garment.vertices_as_particles() if positions is None else positions
        else:
            faces, source, count = garment.faces, garment.faces, garment.vertex_count
            positions = garment.vertices if positions is None else positions
        self.faces, self.particle_count = faces, count
        velocities = np.zeros((count, 3)) if velocities is None else velocities
        springs = np.zeros((0, 2), np.int64) if welded else garment.seam_pairs

        self.model = self._build_model(faces, source, positions, velocities, pinned, springs, colliders, body_mu)
        self.solver = self._build_solver(self_contact, iterations)
        self.pipeline = newton.CollisionPipeline(self.model, soft_contact_gap=config.contact_gap)
        self.contacts = self.pipeline.contacts()
        self.state_0, self.state_1 = self.model.state(), self.model.state()
        self.control = self.model.control()

        # own arrays: the seam-spring ramp, the collider meshes of the projection
        self.spring_initial = wp.clone(self.model.spring_rest_length) if len(springs) else None
        self.sew_scale = wp.array([1.0], dtype=float, device=device)
        self.collider_meshes = [(wp.Mesh(points=wp.array(c.vertices.astype(np.float32), dtype=wp.vec3, device=device),
                                         indices=wp.array(c.faces.astype(np.int32).ravel(), dtype=int, device=device)),
                                 c.watertight) for c in colliders]
        self.damping_factor = float(np.exp(-(config.air_damping if damping is None else damping) / config.fps))
        self.graph = None
        self.frames = 0

    # -- model construction --

    def _build_model(self, faces, source, positions, velocities, pinned, springs, colliders, body_mu):
        """The finalized newton model: particles with the flat panels' masses, FEM triangles, bending
        hinges, seam springs and collider meshes, coloured over springs too."""
        newton, config, count = self.newton, self.config, self.particle_count
        builder = newton.ModelBuilder(up_axis=newton.Axis.Y, gravity=(0.0, -config.gravity, 0.0))
        inv_rest, areas = flat_rest_frames(self.garment.rest, source)
        mass = np.zeros(count)
        np.add.at(mass, faces.ravel(), np.repeat(config.density * areas / 3.0, 3))
        if pinned is not None:
            mass[np.asarray(pinned, np.int64)] = 0.0
        builder.add_particles(positions.tolist(), velocities.tolist(), mass=mass.tolist(),
                              radius=[config.thickness] * count)
        self._add_triangles(builder, config, faces, inv_rest, areas)
        self._add_hinges(builder, faces, source)
        for a, b in springs:
            builder.add_spring(int(a), int(b), config.sew_ke, config.sew_kd, control=0.0)
        self._add_colliders(builder, colliders, body_mu)
        builder.set_coloring(self._coloring(count, faces, springs))
        model = builder.finalize(device=self.device)
        model.soft_contact_ke = config.body_ke
        model.soft_contact_kd = config.body_kd
        model.soft_contact_mu = config.self_contact_mu
        return model

    def _build_solver(self, self_contact: bool | None, iterations: int | None):
        """newton's VBD solver of the model (its adaptive-initialization subclass when configured)."""
        config = self.config
        use_self = config.self_contact if self_contact is None else self_contact
        solver_class = solver_vbd_adaptive() if config.adaptive_init else self.newton.solvers.SolverVBD
        return solver_class(
            self.model, iterations=iterations or config.iterations, friction_epsilon=config.friction_epsilon,
            particle_enable_self_contact=use_self, particle_self_contact_margin=config.self_contact_margin,
            particle_self_contact_gap=config.self_contact_margin)

    def _add_colliders(self, builder, colliders, body_mu) -> None:
        """Static collider meshes: the body (solid, ``body_margin``) and inner garments (open, one thickness)."""
        newton, config = self.newton, self.config
        for col in colliders:
            mu = config.body_mu if body_mu is None else body_mu
            cfg = newton.ModelBuilder.ShapeConfig(ke=config.body_ke, kd=config.body_kd, mu=mu,
                                                  margin=config.body_margin if col.watertight else config.thickness)
            mesh = newton.Mesh(col.vertices.astype(np.float32), col.faces.astype(np.int32).ravel(),
                               compute_inertia=False, is_solid=col.watertight)
            builder.add_shape_mesh(body=-1, mesh=mesh, cfg=cfg, label=col.name)

    @staticmethod
    def _add_triangles(builder, config, faces, inv_rest, areas) -> None:
        """FEM triangles whose rest shape is the flat panel (not the current 3D positions)."""
        q = np.asarray(builder.particle_q)
        cur = 0.5 * np.linalg.norm(np.cross(q[faces[:, 1]] - q[faces[:, 0]], q[faces[:, 2]] - q[faces[:, 0]]), axis=1)
        keep = (cur > 1e-14) & (areas > 0)  # newton drops triangles of zero current area: keep the lists aligned
        faces, inv_rest, areas = faces[keep], inv_rest[keep], areas[keep]
        start, n = len(builder.tri_indices), len(faces)
        builder.add_triangles(faces[:, 0], faces[:, 1], faces[:, 2], tri_ke=[config.stretch_ke] * n,
                              tri_ka=[config.area_ka] * n, tri_kd=[config.membrane_kd] * n,
                              tri_drag=[0.0] * n, tri_lift=[0.0] * n)
        assert len(builder.tri_indices) - start == len(faces)
        builder.tri_poses[start:] = inv_rest.tolist()
        builder.tri_areas[start:] = areas.tolist()

    def _add_hinges(self, builder, faces, source) -> None:
        """Bending hinges (and boundary edges, which self-contact uses) with a flat rest angle."""
        from newton.utils import MeshAdjacency

        adj = MeshAdjacency(faces.astype(np.int32))
        e = np.asarray(adj.edge_indices, np.int64)  # (E, 4): o0, o1, v0, v1
        tri = np.asarray(adj.edge_tri_indices, np.int64)[:, 0]
        # flat length of v0-v1 from the unwelded corners of the first adjacent triangle
        fw, fs = faces[tri], source[tri]
        rest = self.garment.rest / 100.0
        c0 = fs[np.arange(len(e)), np.argmax(fw == e[:, 2:3], axis=1)]
        c1 = fs[np.arange(len(e)), np.argmax(fw == e[:, 3:4], axis=1)]
        start = len(builder.edge_indices)
        cfg = self.config
        builder.add_edges(e[:, 0].tolist(), e[:, 1].tolist(), e[:, 2].tolist(), e[:, 3].tolist(),
                          rest=[0.0] * len(e), edge_ke=[cfg.bend_ke] * len(e), edge_kd=[cfg.bend_kd] * len(e))
        builder.edge_rest_length[start:] = np.linalg.norm(rest[c0] - rest[c1], axis=1).tolist()
        self._hinges = e

    def _coloring(self, count: int, faces: np.ndarray, springs: np.ndarray) -> list:
        """Graph colouring over triangle edges, hinge opposites AND seam springs (newton's own
        colouring ignores springs: both ends in one colour would be solved as Jacobi and overshoot)."""
        from newton.utils import color_graph

        e = self._hinges
        pairs = [faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]], e[e[:, 1] >= 0][:, :2], springs]
        edges = np.unique(np.sort(np.concatenate([p.reshape(-1, 2) for p in pairs]), axis=1), axis=0)
        edges = edges[edges[:, 0] != edges[:, 1]]
        arr = self.wp.array(edges.astype(np.int32), dtype=int, device="cpu")
        return color_graph(count, arr, True, 1.1)

    # -- stepping --

    def simulate(self) -> None:
        """One frame: ``substeps`` of collide + VBD, then damping and the projection out of colliders."""
        wp, cfg = self.wp, self.config
        from dresscode.drape import cloth_kernels as k

        if self.spring_initial is not None:
            wp.launch(k.scale_rest_lengths, dim=len(self.spring_initial),
                      inputs=[self.spring_initial, self.sew_scale, self.model.spring_rest_length], device=self.device)
        for _ in range(self.substeps):
            self.state_0.clear_forces()
            self.pipeline.collide(self.state_0, self.contacts)
            self.solver.step(self.state_0, self.state_1, self.control, self.contacts, self.dt)
            self.state_0, self.state_1 = self.state_1, self.state_0
        wp.launch(k.damp_velocities, dim=self.particle_count, inputs=[self.state_0.particle_qd, self.damping_factor],
                  device=self.device)
        for mesh, watertight in self.collider_meshes:
            wp.launch(k.project_out_of_mesh, dim=self.particle_count,
                      inputs=[mesh.id, k.SIGN_PARITY if watertight else k.SIGN_NORMAL,
                              cfg.project_depth if watertight else 2.0 * cfg.thickness, cfg.thickness,
                              self.model.particle_mass, self.state_0.particle_q, self.state_0.particle_qd],
                      device=self.device)

    def capture(self) -> None:
        """Record one frame as a CUDA graph (CPU: nothing, frames run eagerly)."""
        wp = self.wp
        if not wp.get_device(self.device).is_cuda or self.substeps % 2:
            return
        with wp.ScopedCapture(device=self.device) as cap:
            self.simulate()
        self.graph = cap.graph

    def step(self) -> None:
        """Advance one frame (replaying the CUDA graph when one was captured)."""
        if self.graph is not None:
            self.wp.capture_launch(self.graph)
        else:
            self.simulate()
        self.frames += 1

    # -- controls and read-back --

    def set_gravity(self, on: bool) -> None:
        self.model.set_gravity((0.0, -self.config.gravity if on else 0.0, 0.0))

    def set_sew_scale(self, scale: float) -> None:
        """Seam springs' rest length as a fraction of the initial gap (1 -> 0 while sewing)."""
        self.sew_scale.fill_(float(max(scale, 0.0)))

    def positions(self) -> np.ndarray:
        """(p, 3) float64 particle positions, m."""
        return self.state_0.particle_q.numpy().astype(np.float64)

    def velocities(self) -> np.ndarray:
        """(p, 3) float64 particle velocities, m/s."""
        return self.state_0.particle_qd.numpy().astype(np.float64)

"""``DrapeConfig``: one frozen config for meshing, fabric, time stepping, collision and the gates.

Units are SI (metres, kilograms, seconds, newtons) except where a field's name says otherwise
(``_cm``, ``_mm``, ``_deg``): patterns are in cm, so meshing fields are in cm too. The config is
printed at the start of a drape and saved in ``stats.json``; its content hash keys the batch cache.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

__all__ = ["DrapeConfig", "safer"]


@dataclass(frozen=True)
class DrapeConfig:
    """How a sewing pattern becomes a draped garment mesh."""

    # --- meshing (cm: patterns are in cm) ---
    edge_cm: float = 2.0                 # target triangle edge on the flat panels; 2 cm ~ 3k particles per t-shirt
    min_angle_deg: float = 25.0          # Triangle's quality bound (`q`): no sliver elements
    uv_tile_cm: float = 25.0             # fabric per texture tile: u, v = panel cm / this (tiles repeat)

    # --- fabric (per unit area; a light cotton jersey) ---
    density: float = 0.2                 # kg/m^2 areal density (jersey 0.15-0.2, denim ~0.4)
    stretch_ke: float = 1.0e4            # N/m membrane shear stiffness (newton tri_ke, a Lame mu times thickness)
    area_ka: float = 1.0e4               # N/m membrane area stiffness (newton tri_ka, a Lame lambda times thickness)
    membrane_kd: float = 10.0            # N s/m damping of the membrane strain rate (tri_kd)
    bend_ke: float = 5.0e-4              # N m bending stiffness per hinge (edge_ke): soft, as cloth is
    bend_kd: float = 0.0                 # N m s damping of the hinge angle rate (edge_kd); 0: it costs 40% of a step
    thickness: float = 0.003             # m, collision radius of a particle: the cloth's half thickness + clearance

    # --- contact ---
    body_ke: float = 5.0e4               # N/m body contact stiffness (ShapeConfig.ke); 1e4 let taut cloth sink to the skin
    body_kd: float = 1.0e-2              # N s/m body contact damping (ShapeConfig.kd)
    body_mu: float = 0.5                 # Coulomb friction cloth-body (GarmentCode: 0.5)
    body_margin: float = 0.002           # m, the body's collision skin: contact at thickness + this from the mesh
    contact_gap: float = 0.01            # m, detection-only distance added to the particle radius
    friction_epsilon: float = 1.0e-3     # m/s, friction smoothing; newton's 1e-2 let skirts creep down the hips
    project_depth: float = 0.05          # m, particles found this deep inside a collider are pushed out (own kernel)
    self_contact: bool = True            # VBD cloth self-contact (vertex-triangle + edge-edge)
    self_contact_margin: float = 0.003   # m, self-contact interaction distance
    self_contact_mu: float = 0.2         # cloth-cloth friction (applies to self-contact only)

    # --- time stepping (60 fps frames of substeps) ---
    fps: float = 60.0                    # frames per simulated second; the kinetic-energy test runs per frame
    substeps: int = 4                    # solver steps per frame (dt = 1 / (fps * substeps))
    iterations: int = 8                  # VBD Gauss-Seidel sweeps per step (fewer: softer cloth at fine meshes)
    adaptive_init: bool = True           # start each step's sweeps from the last acceleration, not from the full
                                         # gravity step (VBD paper): resting cloth then hangs at its true stretch
    air_damping: float = 3.0             # 1/s, velocity damping applied each frame (air drag + settling)
    gravity: float = 9.81                # m/s^2, along -y (the body frame's down)

    # --- sewing: springs ramped to zero rest length with gravity off, then weld stitched pairs ---
    wrap_legs: bool = True               # start trouser legs curved around the body's legs, seams at their sides
                                         # (flat, a flared leg's inseam catches on the knee: trousers.wrap_leg_panels)
    sew_seconds: float = 0.35            # s of ramp: rest length goes from the initial gap to 0 (PEERS: ~0.3 s)
    sew_hold_seconds: float = 0.4        # s at most after the ramp, waiting for every pair to close
    sew_substeps: int = 4                # solver steps per frame while sewing (quasi-static, gravity off)
    sew_iterations: int = 4              # VBD sweeps per step while sewing
    sew_damping: float = 20.0            # 1/s velocity damping while sewing: quasi-static, no overshoot at the seams
    sew_mu: float = 0.0                  # friction while sewing: panels slide into place (and over inner layers)
    sew_ke: float = 1.0e4                # N/m stiffness of a seam spring
    sew_kd: float = 0.1                  # N s/m damping of a seam spring's length rate
    weld_gap_mm: float = 3.0             # weld once every seam pair is this close (or the gap stops closing)

    # --- draping and the static convergence test ---
    drape_seconds: float = 2.0           # s of gravity at most after the weld
    settle_min_seconds: float = 0.5      # s of gravity at least before the energy test may stop it
    rest_speed: float = 0.02             # m/s: static once the rms particle speed stays below this
    rest_frames: int = 5                 # ... for this many consecutive frames
    attach_waist: bool = True            # pin the free waist edge of skirts/trousers where sewing left it (a waistband)

    # --- quality gates (stats.json; a drape failing one is retried once with safer settings) ---
    # (the seam bounds apply to each pair's distance past its gather allowance, the sagitta that the
    # excess cloth of a gathered seam buckles to: quality.gather_allowance; 0 on plain seams)
    max_seam_gap_p95_mm: float = 5.0     # 95th percentile of the seam-pair distances the weld had to close
    max_seam_gap_mm: float = 10.0        # largest seam-pair distance the weld had to close (corners aside)
    max_junction_gap_mm: float = 20.0    # ... at corners (seam ends, 3+ panel junctions) and on heavy gathers (> 25 %)
    inside_depth_mm: float = 2.0         # a vertex counts as inside the body past this depth
    max_inside_share: float = 0.01       # share of vertices allowed inside the body
    max_p99_stretch: float = 0.20        # 99th percentile of edge stretch (0.2 = 20 % past the flat length)
    max_stretch: float = 0.60            # largest edge stretch: past this the cloth is torn or caught
    max_junction_stretch: float = 1.0    # ... within one edge_cm of a 3+ panel junction (armpit, crotch), whose
                                         # corners the weld pulls together across up to max_junction_gap_mm
    max_self_collisions: int = 300       # GarmentCode's self-collision budget (triangle pairs)
    knot_radius_cm: float = 5.0          # the knot gate's disc: no more intersecting triangles within it than two
                                         # layers of the disc hold (quality.knot_bound: 90 at 2 cm edges)
    min_hang_ratio: float = 0.5          # the hem comes down at least this share of the length it hangs (p10;
                                         # 1 straight, 0.87 a 30-degree flare; dresscode.drape.hang)
    max_drop_mm: float = 80.0            # the garment's top may sink this far after the weld (else it slipped)
    max_speed: float = 50.0              # m/s: faster means the simulation exploded

    def hashable(self) -> dict:
        """A JSON-ready dict of every field (the cache key and the saved config)."""
        return asdict(self)



def safer(config: DrapeConfig) -> DrapeConfig:
    """The retry settings: half the drape step, more sweeps, a slower sewing ramp with a longer hold.

    The sewing step stays: halving it made stiff seam springs overshoot (a jumpsuit's crotch
    exploded at 8 substeps where 4 sewed it)."""
    return replace(config, substeps=config.substeps * 2, iterations=config.iterations + 4,
                   sew_iterations=config.sew_iterations + 2, sew_seconds=config.sew_seconds * 1.5,
                   sew_hold_seconds=config.sew_hold_seconds * 1.5, air_damping=config.air_damping * 1.5,
                   drape_seconds=config.drape_seconds * 1.25)

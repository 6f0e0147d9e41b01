"""Drape simulation: meshing invariants, physical invariants of short coarse drapes on CPU, export.

The simulations use a coarse mesh (4-5 cm) and short times so that the file runs in about two
minutes on two cores (kernels compile once per machine into warp's cache). Real data: the 2021
two-panel skirt on the SMPL template body it was made for; the library t-shirt on the default body.
"""

from __future__ import annotations

import json
import struct
from dataclasses import replace

import numpy as np
import pytest

from dresscode.drape.config import DrapeConfig, safer
from dresscode.drape.mesh import mesh_pattern, resample_curve, union_find
from dresscode.drape.quality import DrapeError, FailureReason, edge_stretch
from dresscode.pattern.geometry import place_points

FAST = DrapeConfig(edge_cm=4.0, drape_seconds=1.2, settle_min_seconds=0.4, sew_hold_seconds=0.3)
FREE = replace(FAST, attach_waist=False)  # no waistband pins: friction alone must hold the skirt up


@pytest.fixture(scope="session")
def skirt(shared_data):
    from dresscode.pattern.spec import load_pattern

    return load_pattern(shared_data / "templates-2021" / "skirts" / "skirt_2_panels.json")


@pytest.fixture(scope="session")
def smpl(shared_data):
    from dresscode.body import load_body_obj

    return load_body_obj(shared_data / "bodies" / "f_smpl_template.obj")


@pytest.fixture(scope="session")
def library_patterns():
    from dresscode.garments.library import templates_for
    from dresscode.garments.template import Template

    specs = templates_for()
    return {n: Template.from_spec(specs[n], name=n).sample(np.random.default_rng(0)).pattern
            for n in ("tshirt", "jacket", "skirt_2_panels")}


# --- meshing (no simulation) -----------------------------------------------------------------------

def test_resample_is_uniform_by_arc_length_and_keeps_ends():
    t = np.linspace(0, 1, 200) ** 2  # non-uniform parameter
    curve = np.stack([np.cos(t * np.pi), np.sin(t * np.pi)], 1)
    pts = resample_curve(curve, 10)
    steps = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    assert len(pts) == 11 and np.allclose(pts[[0, -1]], curve[[0, -1]])
    assert steps.std() / steps.mean() < 1e-3


def test_union_find_merges_chains():
    labels = union_find(6, np.array([[0, 3], [3, 5], [1, 2]]))
    assert labels[0] == labels[3] == labels[5] and labels[1] == labels[2] and len(set(labels)) == 3


def test_stitched_edges_get_equal_counts_and_pair_by_placement(template_files):
    from dresscode.pattern.spec import load_pattern

    for path in template_files:
        pattern = load_pattern(path)
        g = mesh_pattern(pattern, edge_cm=3.0)
        for i, s in enumerate(pattern.stitches):
            va, vb = g.edge_vertices[(s.a.panel, s.a.edge)], g.edge_vertices[(s.b.panel, s.b.edge)]
            assert len(va) == len(vb), f"{path.name} stitch {i}"
        # paired vertices sit at the same fraction along both edges: the pairing follows the 3D placement
        # (side seams of front and back run opposite ways, so the pair partners are at equal heights)
        assert g.seam_pairs.shape[1] == 2 and len(g.seam_pairs) == len(g.seam_stitch) == len(g.seam_end)
        assert g.particle_count < g.vertex_count
        assert np.isin(np.arange(len(g.panel_names)), g.vertex_panel).all()


def test_side_seams_pair_at_equal_heights(skirt):
    g = mesh_pattern(skirt, edge_cm=3.0)
    a, b = g.vertices[g.seam_pairs[:, 0]], g.vertices[g.seam_pairs[:, 1]]
    assert np.abs(a[:, 1] - b[:, 1]).max() < 0.01  # metres: pairs match along the seam, not flipped


def test_mesh_units_uvs_and_rest_shape(skirt):
    cfg = DrapeConfig()
    g = mesh_pattern(skirt, edge_cm=2.0, uv_tile_cm=cfg.uv_tile_cm)
    lengths = g.edge_rest_lengths * 100
    assert 1.6 < lengths.mean() < 2.4 and lengths.max() < 4.0  # cm
    # uv = panel cm / tile size: a 25 cm tile spans one unit of uv
    for pid, name in enumerate(g.panel_names):
        m = g.vertex_panel == pid
        assert np.allclose((g.uv[m] - g.uv[m].min(0)) * cfg.uv_tile_cm, g.rest[m] - g.rest[m].min(0))
        panel = skirt.panels[name]
        assert np.allclose(g.vertices[m], place_points(g.rest[m], panel.rotation, panel.translation) / 100)
    # faces are counter-clockwise on the flat panel
    d1, d2 = g.rest[g.faces[:, 1]] - g.rest[g.faces[:, 0]], g.rest[g.faces[:, 2]] - g.rest[g.faces[:, 0]]
    assert (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0] > 0).all()
    assert np.allclose(edge_stretch(g.vertices, g.edges, g.edge_rest_lengths), 0, atol=1e-9)


def test_every_library_template_meshes():
    from dresscode.garments.library import templates_for
    from dresscode.garments.template import Template

    for name, spec in templates_for().items():
        pattern = Template.from_spec(spec, name=name).sample(np.random.default_rng(1)).pattern
        g = mesh_pattern(pattern, edge_cm=3.0)
        assert len(g.welded_faces) > 0.95 * len(g.faces), name


def test_trouser_legs_wrap_around_the_legs(library_patterns):
    from dresscode.body import default_body
    from dresscode.drape.quality import self_intersections
    from dresscode.drape.trousers import leg_tubes, wrap_leg_panels
    from dresscode.garments.library import templates_for
    from dresscode.garments.template import Template

    body = default_body()
    crotch, knee = float(body.landmarks["crotch"][1]), float(body.landmarks["knee_left"][1])
    template = Template.from_spec(templates_for()["pants"], name="pants")
    rng = np.random.default_rng(0)
    ankle = float(body.landmarks["ankle_left"][1])
    long_legs = [g for g in (mesh_pattern(template.sample(rng).pattern, edge_cm=3.0) for _ in range(12))
                 if g.vertices[:, 1].min() < knee][:4]  # full-length trousers (shorts stay flat)
    assert len(long_legs) >= 3
    for g in long_legs:  # wide legs among them: their arcs are moved out from the body's middle
        assert len(leg_tubes(g, crotch)) == 2
        w = wrap_leg_panels(g, np.asarray(body.vertices), crotch, knee_y=knee, ankle_y=ankle)
        y = g.vertices[g.seam_pairs[:, 0], 1]
        leg = (y < crotch - 0.3) & (y > ankle + 0.03)  # pairs fully wrapped, above the foot
        gap = lambda m: np.linalg.norm(m.vertices[m.seam_pairs[leg, 0]] - m.vertices[m.seam_pairs[leg, 1]], axis=1)
        # the front and back arcs end a clearance (2 cm) apart at the seams: they had overlapped by 4-11 cm
        # on wide legs and at slanted hems, then met edge to edge, and sewed through each other
        assert 0.01 < gap(w).min() and gap(w).max() < 0.03 < gap(g).min()
        # no cloth passes through cloth before the sewing begins (a curved hem's lowest rows were turned by
        # up to 100 degrees and folded over themselves; wide legs' arcs crossed at the seams: 90-270 pairs)
        assert self_intersections(w.vertices, w.faces)[0] <= 2
    # a leg hanging past the ankle goes on as a tube round the ankle: round the foot (its section 7 cm
    # longer), the hem stood out over the instep and folded up into a cuff as it fell
    rng = np.random.default_rng(0)
    low = min((mesh_pattern(template.sample(rng).pattern, edge_cm=3.0) for _ in range(12)),
              key=lambda m: m.vertices[:, 1].min())  # the longest legs of twelve draws
    assert low.vertices[:, 1].min() < ankle - 0.03
    for at, wider in ((ankle, False), (None, True)):
        v = wrap_leg_panels(low, np.asarray(body.vertices), crotch, knee_y=knee, ankle_y=at).vertices
        right = v[:, 0] < 0
        spread = lambda lo, hi: np.ptp(v[right & (v[:, 1] >= lo) & (v[:, 1] < hi)][:, 2])  # front to back, m
        assert bool(spread(v[:, 1].min(), ankle - 0.01) > spread(ankle, ankle + 0.02) + 0.01) == wider
    tee = mesh_pattern(library_patterns["tshirt"], edge_cm=3.0)
    assert wrap_leg_panels(tee, np.asarray(body.vertices), crotch, knee_y=knee) is tee


def test_bad_stitch_is_a_pattern_failure(skirt):
    from dresscode.pattern.core import EdgeRef, Stitch

    twice = skirt.with_(stitches=skirt.stitches + (Stitch(EdgeRef("front", 1), EdgeRef("back", 0)),))
    with pytest.raises(DrapeError) as err:
        mesh_pattern(twice)
    assert err.value.reason is FailureReason.PATTERN


def test_safer_config_halves_the_step():
    s = safer(DrapeConfig())
    assert s.substeps == 2 * DrapeConfig().substeps and s.iterations > DrapeConfig().iterations


# --- kernels: measures on known geometry ---------------------------------------------------------

def test_signed_distance_and_self_intersection_kernels():
    import trimesh

    from dresscode.drape.quality import count_self_intersections, signed_distances
    from dresscode.drape.solver import Collider

    sphere = trimesh.creation.icosphere(subdivisions=3, radius=0.5)
    col = Collider(np.asarray(sphere.vertices), np.asarray(sphere.faces), True, "sphere")
    d = signed_distances(np.array([[0, 0, 0.0], [0, 0.7, 0], [0.45, 0, 0]]), col)
    assert d[0] == pytest.approx(-0.5, abs=0.01) and d[1] == pytest.approx(0.2, abs=0.01) and d[2] < 0
    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0.2, 0.2, -0.5], [0.2, 0.2, 0.5], [0.3, 0.9, 0.0]], float)
    assert count_self_intersections(pts, np.array([[0, 1, 2], [3, 4, 5]])) == 1
    assert count_self_intersections(pts, np.array([[0, 1, 2], [0, 4, 5]])) == 0  # neighbours do not count


# --- simulations (CPU, coarse) ---------------------------------------------------------------------

def _hang_strip(config: DrapeConfig, *, seconds: float = 1.0) -> float:
    """A 10 x 60 cm strip pinned along its top edge, hanging for ``seconds`` -> p99 edge stretch."""
    from dresscode.drape.solver import ClothSolver
    from dresscode.pattern.core import Edge, Panel, Pattern

    corners = ((0.0, 0.0), (10.0, 0.0), (10.0, 60.0), (0.0, 60.0))
    strip = Panel("strip", corners, tuple(Edge(i, (i + 1) % 4) for i in range(4)), translation=(0.0, 100.0, 0.0))
    g = mesh_pattern(Pattern("strip", {"strip": strip}), edge_cm=config.edge_cm)
    x = g.vertices_as_particles()
    solver = ClothSolver(g, config, [], device="cpu", welded=True, self_contact=False,
                         pinned=np.nonzero(x[:, 1] > x[:, 1].max() - 1e-6)[0])
    solver.set_gravity(True)
    for _ in range(int(seconds * config.fps)):
        solver.step()
    return float(np.percentile(edge_stretch(solver.positions()[g.weld], g.edges, g.edge_rest_lengths), 99))


def test_adaptive_init_lets_hanging_cloth_rest_at_its_true_stretch():
    """A few VBD sweeps per step started at the inertial target leave a hanging panel sagging as if
    gravity were many times stronger (the stretch gate's failures at 2 cm); started from the last
    acceleration (the VBD paper's adaptive initialization) the same sweeps let it hang near its
    physical stretch (12 g of strip on a 10 cm edge at 1e4 N/m: far below 1 %)."""
    cfg = replace(DrapeConfig(), self_contact=False)
    adaptive, inertial = _hang_strip(cfg), _hang_strip(replace(cfg, adaptive_init=False))
    assert adaptive < 0.02 and inertial > 3 * adaptive, (adaptive, inertial)


@pytest.fixture(scope="session")
def draped_skirt(skirt, smpl):
    from dresscode.drape.run import drape_pattern

    return drape_pattern(skirt, smpl, config=FREE, device="cpu", retry=False)


def test_skirt_drape_invariants(draped_skirt, skirt):
    r, s = draped_skirt, draped_skirt.stats
    assert s.finite and np.isfinite(r.particles).all()
    assert s.seam_gap_p95_mm <= 5.0 and s.seam_gap_mm <= FAST.max_seam_gap_mm and s.final_seam_gap_mm == 0.0
    assert s.inside_share <= 0.01 and s.max_depth_mm < 5.0  # nothing (meaningfully) inside the body
    assert s.p99_stretch < 0.15 and s.max_stretch < 0.35
    assert s.max_speed < 1.0, "came to rest"
    # the skirt stays at the waist: its top is within 4 cm of where the pattern put it
    top0 = mesh_pattern(skirt, edge_cm=FAST.edge_cm).vertices[:, 1].max()
    assert abs(r.vertices[:, 1].max() - top0) < 0.04 and s.drop_mm < 40
    assert s.ok, s.message


@pytest.fixture(scope="session")
def draped_tee(library_patterns):
    from dresscode.drape.run import drape_pattern

    return drape_pattern(library_patterns["tshirt"], None, config=FAST, device="cpu", retry=False)


def test_tshirt_drape_invariants(draped_tee):
    s = draped_tee.stats
    assert s.finite and s.ok, s.message
    assert s.inside_share <= 0.01 and s.seam_gap_p95_mm <= 5.0 and s.self_collisions <= FAST.max_self_collisions
    # the shoulders carry it: the top of the garment stays at the shoulders (default body: y ~ 0.27 m)
    assert 0.25 < draped_tee.vertices[:, 1].max() < 0.40


def test_export_glb_obj_and_stats(draped_tee, tmp_path):
    import trimesh

    from dresscode.drape.export import write_garment

    paths = write_garment(draped_tee, tmp_path)
    for name in ("garment.glb", "garment.obj", "garment.mtl", "stats.json", "body.obj"):
        assert (tmp_path / name).is_file(), name
    _check_glb(tmp_path / "garment.glb")
    scene = trimesh.load(paths["glb"], force="scene", process=False)
    g = draped_tee.garment
    assert set(scene.geometry) == {g.name, "body"}  # the body is a node of its own
    mesh = scene.geometry[g.name]
    assert mesh.vertices.shape == (g.vertex_count, 3) and np.allclose(mesh.visual.uv, g.uv, atol=1e-5)
    obj = trimesh.load(paths["obj"], force="mesh", process=False)
    assert len(obj.faces) == len(g.faces)
    text = paths["obj"].read_text()
    assert "mtllib garment.mtl" in text and all(f"g {n}" in text for n in g.panel_names)
    stats = json.loads(paths["stats"].read_text())
    assert stats["ok"] and stats["config"]["edge_cm"] == FAST.edge_cm and stats["panels"] == list(g.panel_names)


def _check_glb(path) -> None:
    """Structural glTF 2.0 checks: header, chunks, accessors inside their buffer views, counts agree."""
    data = path.read_bytes()
    magic, version, length = struct.unpack("<III", data[:12])
    assert magic == 0x46546C67 and version == 2 and length == len(data)
    jlen, jtype = struct.unpack("<II", data[12:20])
    assert jtype == 0x4E4F534A
    gltf = json.loads(data[20:20 + jlen])
    blen, btype = struct.unpack("<II", data[20 + jlen:28 + jlen])
    assert btype == 0x004E4942 and gltf["asset"]["version"] == "2.0"
    assert gltf["buffers"][0]["byteLength"] <= blen
    size = {5126: 4, 5125: 4, 5123: 2, 5121: 1}
    width = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}
    for acc in gltf["accessors"]:
        view = gltf["bufferViews"][acc["bufferView"]]
        assert view["byteOffset"] + view["byteLength"] <= gltf["buffers"][0]["byteLength"]
        assert acc.get("byteOffset", 0) + acc["count"] * size[acc["componentType"]] * width[acc["type"]] <= view["byteLength"]
    prim = gltf["meshes"][0]["primitives"][0]
    counts = {gltf["accessors"][i]["count"] for k, i in prim["attributes"].items()}
    assert {"POSITION", "NORMAL", "TEXCOORD_0"} <= set(prim["attributes"]) and len(counts) == 1
    mat = gltf["materials"][prim["material"]]
    assert "pbrMetallicRoughness" in mat and mat["doubleSided"]


def test_failed_gate_is_classified_and_retried_once(skirt, smpl):
    from dresscode.drape.run import drape_pattern

    impossible = replace(FAST, edge_cm=6.0, max_stretch=-1.0, drape_seconds=0.3, settle_min_seconds=0.1,
                         sew_seconds=0.2, sew_hold_seconds=0.1)
    r = drape_pattern(skirt, smpl, config=impossible, device="cpu")
    assert not r.stats.ok and r.stats.reason == "stretch" and r.stats.attempts == 2
    assert r.stats.retried_because == "stretch" and r.config.substeps == 2 * impossible.substeps


@pytest.mark.slow
def test_tee_under_jacket(library_patterns, tmp_path):
    from dresscode.drape.export import write_outfit
    from dresscode.drape.layering import drape_outfit

    cfg = replace(FAST, edge_cm=5.0)
    tee, jacket = drape_outfit([library_patterns["tshirt"], library_patterns["jacket"]], config=cfg, device="cpu",
                               retry=False)
    assert jacket.layers == ("tshirt",) and tee.layers == ()
    for r in (tee, jacket):
        assert r.stats.finite and r.stats.inside_share <= 0.01, r.stats.message
    assert jacket.stats.layer_inside_share <= 0.02 and jacket.stats.seam_gap_p95_mm <= 5.0
    paths = write_outfit([tee, jacket], tmp_path)
    _check_glb(paths["glb"])


@pytest.mark.gpu
def test_skirt_on_cuda_matches_cpu_invariants(skirt, smpl):
    from dresscode.drape.run import drape_pattern

    r = drape_pattern(skirt, smpl, config=FAST, device="cuda", retry=False)
    assert r.stats.ok and r.stats.device.startswith("cuda"), r.stats.message
    assert r.stats.inside_share <= 0.01 and r.stats.seam_gap_p95_mm <= 5.0


def test_ambiguous_placement_pairs_edges_as_one_surface():
    """A hood stands perpendicular on the neckline: the placement cannot tell the direction, the
    surface can (two outward-facing panels run their shared edge in opposite directions)."""
    from dresscode.drape.mesh import _runs_opposite
    from dresscode.garments.library import templates_for
    from dresscode.garments.template import Template

    p = Template.from_spec(templates_for()["hooded_jacket"], name="h").sample(np.random.default_rng(0)).pattern
    assert all(_runs_opposite(p, s.a, s.b) for s in p.stitches)


def test_waist_attachment_picks_the_skirt_waist_only(skirt, smpl, library_patterns):
    from dresscode.drape.run import waist_particles

    g = mesh_pattern(skirt, edge_cm=3.0)
    start = g.vertices_as_particles()
    pinned = waist_particles(g, start, float(start[:, 1].max()) - 0.02)
    assert len(pinned) > 10 and np.allclose(start[pinned, 1], start[:, 1].max(), atol=0.03)
    tee = mesh_pattern(library_patterns["tshirt"], edge_cm=3.0)
    assert len(waist_particles(tee, tee.vertices_as_particles(), float(smpl.landmarks["waist"][1]))) == 0


def test_importing_drape_loads_no_simulator():
    import subprocess
    import sys

    code = ("import sys, dresscode.drape, dresscode.drape.cli; "
            "print(any(m.split('.')[0] in ('warp', 'newton', 'prefect') for m in sys.modules))")
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True).stdout.strip() == "False"


def test_cli_drapes_one_pattern_without_orchestrator(shared_data, tmp_path):
    import argparse

    from dresscode.drape.cli import add_drape_parser
    from dresscode.errors import DressCodeError

    parser = argparse.ArgumentParser()
    add_drape_parser(parser.add_subparsers())
    spec = shared_data / "templates-2021" / "skirts" / "skirt_2_panels.json"
    body = shared_data / "bodies" / "f_smpl_template.obj"
    args = parser.parse_args(["drape", str(spec), "--out", str(tmp_path), "--body", str(body), "--edge-cm", "6",
                              "--no-self-contact", "--no-orchestrator", "--device", "cpu"])
    assert args.func(args) == 0
    assert all((tmp_path / f).is_file() for f in ("garment.glb", "garment.obj", "garment.mtl", "stats.json"))
    assert json.loads((tmp_path / "stats.json").read_text())["config"]["edge_cm"] == 6.0
    bad = parser.parse_args(["drape", str(tmp_path / "missing.json"), "--out", str(tmp_path), "--no-orchestrator"])
    with pytest.raises(DressCodeError, match="missing.json"):
        bad.func(bad)


def test_the_hang_gate_passes_a_hanging_tee_and_fails_one_that_rode_up(draped_tee, library_patterns):
    from dataclasses import replace

    from dresscode.drape.hang import hang_ratios, hanging_panels
    from dresscode.drape.quality import FailureReason, classify, describe

    r, pattern = draped_tee, library_patterns["tshirt"]
    g, config = r.garment, r.config
    hanging = hanging_panels(pattern)
    assert hanging and not any("sleeve" in name for name in hanging)  # the front and back hang; sleeves lie across
    assert config.min_hang_ratio < r.stats.hang_p10 <= 1.05 and classify(r.stats, config) is None
    # the same drape with the bodice ridden up: every point of it at 40% of its drop below the top
    verts = r.vertices.copy()
    for i, name in enumerate(g.panel_names):
        if name in hanging:
            idx = np.nonzero(g.vertex_panel == i)[0]
            top = verts[idx, 1].max()
            verts[idx, 1] = top - 0.4 * (top - verts[idx, 1])
    ratios = hang_ratios(g, verts, hanging)
    assert np.allclose(np.percentile(ratios, 10), 0.4 * np.percentile(hang_ratios(g, r.vertices, hanging), 10))
    rode_up = replace(r.stats, hang_p10=float(np.percentile(ratios, 10)))
    assert classify(rode_up, config) is FailureReason.HANG
    assert "rode up" in describe(rode_up, config, FailureReason.HANG)
    assert hang_ratios(g, r.vertices, ()).size == 0  # no hanging panel (a lone sleeve): nothing to judge


def _sheet(angle_deg: float, offset_m: float, size_m: float = 0.1, step_m: float = 0.02):
    """A square sheet of 2 cm triangles through (0, offset, 0), tilted about x by angle_deg: (points, faces)."""
    n = int(round(size_m / step_m)) + 1
    u, w = np.meshgrid(np.linspace(-size_m / 2, size_m / 2, n), np.linspace(-size_m / 2, size_m / 2, n))
    t = np.radians(angle_deg)
    pts = np.stack([u.ravel(), offset_m + w.ravel() * np.sin(t), w.ravel() * np.cos(t)], axis=1)
    i = np.arange(n * n).reshape(n, n)
    a, b, c, d = i[:-1, :-1].ravel(), i[:-1, 1:].ravel(), i[1:, :-1].ravel(), i[1:, 1:].ravel()
    return pts, np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)])


def _sheets(specs):
    points, faces = [], []
    for angle, offset in specs:
        p, f = _sheet(angle, offset)
        faces.append(f + sum(len(q) for q in points))
        points.append(p)
    return np.concatenate(points), np.concatenate(faces)


def test_self_intersections_count_cloth_through_cloth_not_cloth_beside_it():
    from dresscode.drape.quality import self_intersections

    # two triangles of a wrapped trouser leg (m): they straddle each other's planes, but where those planes
    # meet, their spans lie 8 mm apart. warp's intersect_tri_tri snaps a vertex within about 2.5 mm of the
    # other plane (at 2 cm triangles) onto it and counted this pair; on draped trousers 4 in 10 of its
    # crossings were such pairs
    pair = np.array([[-0.03019, -1.04032, 0.01367], [-0.02102, -1.02846, -0.01826], [-0.02349, -1.02056, -0.0053],
                     [-0.02344, -1.04028, -0.00473], [-0.02144, -1.04025, -0.02422], [-0.02213, -1.0222, -0.05011]])
    assert self_intersections(pair, np.array([[0, 1, 2], [3, 4, 5]]))[0] == 0
    # the same pair with the second triangle moved 1 cm along the line where the planes meet, into the first
    shift = np.cross(np.cross(pair[1] - pair[0], pair[2] - pair[0]), np.cross(pair[4] - pair[3], pair[5] - pair[3]))
    moved = pair.copy()
    for sign in (1, -1):
        moved[3:] = pair[3:] + sign * 0.01 * shift / np.linalg.norm(shift)
        if self_intersections(moved, np.array([[0, 1, 2], [3, 4, 5]]))[0]:
            break
    else:
        raise AssertionError("the moved pair should cross")
    # layers of 2 cm triangles 1 mm and 2.5 mm apart, one over the other (a fold pressed flat): no crossing
    for gap in (0.001, 0.0025):
        points, faces = _sheets([(0, 0.0), (0, gap)])
        assert self_intersections(points, faces)[0] == 0
    # a sheet crossing another at a shallow 5 degrees: a line of real crossings, on both sheets
    points, faces = _sheets([(0, 0.0), (5, 0.0)])
    pairs, hit = self_intersections(points, faces)
    assert pairs > 0 and hit[:len(faces) // 2].any() and hit[len(faces) // 2:].any()


def test_the_knot_gate_fails_cloth_folded_through_itself_and_passes_touching_layers(draped_tee):
    from dataclasses import replace

    from dresscode.drape.quality import FailureReason, classify, describe, knot_bound, knot_density, self_intersections

    config = DrapeConfig()  # the sheets are meshed at its 2 cm
    bound = knot_bound(config.edge_cm, config.knot_radius_cm)
    assert bound == 90  # two layers of a 5 cm disc of 2 cm triangles
    radius = config.knot_radius_cm / 100
    # eleven sheets crossing one another along lines a few cm apart, in one place: a crumpled knot
    points, faces = _sheets([(a, 0.012 * (k % 3 - 1)) for k, a in enumerate(range(-75, 76, 15))])
    pairs, hit = self_intersections(points, faces)
    assert pairs > 0 and knot_density(points, faces, hit, radius) > bound
    # one fold crossing another: a line of intersections, well under the bound
    points, faces = _sheets([(-20, 0.0), (20, 0.0)])
    pairs, hit = self_intersections(points, faces)
    assert 0 < knot_density(points, faces, hit, radius) < bound / 2
    # eight layers lying on one another, 5 mm apart: they touch nowhere through each other
    points, faces = _sheets([(0, 0.005 * k) for k in range(8)])
    none = np.zeros(len(faces), bool)
    assert self_intersections(points, faces)[0] == 0 and knot_density(points, faces, none, radius) == 0
    s, config = draped_tee.stats, draped_tee.config  # the draped tee (at its own mesh): few, scattered crossings
    bound = knot_bound(config.edge_cm, config.knot_radius_cm)
    assert 0 <= s.knot_triangles <= bound and classify(s, config) is None
    knotted = replace(s, knot_triangles=bound + 1)
    assert classify(knotted, config) is FailureReason.KNOT and "knot" in describe(knotted, config, FailureReason.KNOT)


def test_the_stretch_gate_gives_the_cloth_round_a_corner_its_own_bound(draped_tee):
    from dataclasses import replace

    from dresscode.drape.quality import FailureReason, classify, describe, edge_stretch

    g, config, s = draped_tee.garment, draped_tee.config, draped_tee.stats
    zone = g.junction_edges(config.edge_cm)
    size = np.bincount(g.weld, minlength=g.particle_count)
    junctions = np.nonzero(size[g.weld] > 2)[0]  # the tee's armpits and neck corners: 3+ panels meet
    ends = np.unique(g.seam_pairs[g.seam_end])  # and the seams' ends: the hems of the side and underarm seams
    corners = np.union1d(junctions, ends)
    # the zones are a ring round each corner, not the garment (6 % of this coarse tee's edges, 2-3 % at 2 cm)
    assert len(junctions) and len(np.setdiff1d(ends, junctions)) and zone.any() and zone.mean() < 0.1
    for only in (junctions, np.setdiff1d(ends, junctions)):  # both kinds of corner have their zone
        assert np.isin(g.edges[zone], only).any()
    mid = 0.5 * (g.rest[g.edges[zone, 0]] + g.rest[g.edges[zone, 1]])
    panel = g.vertex_panel[g.edges[zone, 0]]
    near = [np.linalg.norm(g.rest[corners[g.vertex_panel[corners] == k]] - m, axis=1).min() for m, k in zip(mid, panel)]
    assert max(near) <= config.edge_cm + 1e-9  # every zone edge is within one edge length of a corner on its panel
    stretch = edge_stretch(draped_tee.vertices, g.edges, g.edge_rest_lengths)
    assert s.max_stretch == pytest.approx(stretch[~zone].max()) and s.junction_stretch == pytest.approx(stretch[zone].max())
    # a corner pulled to 90 % by the weld passes; the same stretch away from a junction, or 120 % at one, fails
    assert classify(replace(s, junction_stretch=0.9), config) is None
    torn = replace(s, max_stretch=0.9)
    assert classify(torn, config) is FailureReason.STRETCH
    over = replace(s, junction_stretch=1.2)
    assert classify(over, config) is FailureReason.STRETCH and "junctions 120%" in describe(over, config,
                                                                                             FailureReason.STRETCH)


def test_the_displacement_gate_fails_a_garment_that_fell_off_what_holds_it(draped_tee, library_patterns):
    from dataclasses import replace

    from dresscode.body import default_body
    from dresscode.drape.hang import support, top_above_cm
    from dresscode.drape.quality import FailureReason, classify, describe

    body = default_body()
    panels, line, name = support(library_patterns["tshirt"], body)  # a top hangs from the shoulders
    assert name == "bust" and panels and line == pytest.approx(body.landmark_y("bust") * 100, abs=0.5)
    skirt = support(library_patterns["skirt_2_panels"], body)  # a skirt is held at the waist or hips
    assert skirt[2] == "hips" and skirt[1] == pytest.approx(body.landmark_y("hip") * 100, abs=0.5)
    g, s, config = draped_tee.garment, draped_tee.stats, draped_tee.config
    above = top_above_cm(g, draped_tee.vertices, panels, line)
    assert s.support_line == "bust" and s.top_above_cm == pytest.approx(above) and above > 0
    assert classify(s, config) is None
    fallen = draped_tee.vertices - np.array([0.0, (above + 5.0) / 100.0, 0.0])  # the tee 5 cm under the bust
    assert top_above_cm(g, fallen, panels, line) == pytest.approx(-5.0, abs=1e-6)
    displaced = replace(s, top_above_cm=-5.0)
    assert classify(displaced, config) is FailureReason.DISPLACED
    assert "5 cm below the bust" in describe(displaced, config, FailureReason.DISPLACED)

"""Sewing-pattern specs at and past the limits of what a garment can be, and the steps that read them.

A fuzz probe of mutated specs found each case below: a spec 800 km wide took 23 GB to draw, 1e30 cm
coordinates and infinite edge lengths passed validation, validation memory grew with the square of
the vertex count, tokenizing a dataset of loose specs failed on their missing category and a
3,000-edge panel hung the simplifier, a NUL in a panel name made malformed SVG, a duplicate JSON key
silently replaced a panel, and ``dresscode drape`` simulated a spec that ingest rejects. Every one is
now one :class:`PatternError` (or quarantine row, or drape row) naming the file, panel, edge and the
limit, in bounded time and memory.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
import tracemalloc
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from dresscode.config import IngestConfig
from dresscode.data.ingest import build_dataset, resolve_dataset
from dresscode.errors import PatternError
from dresscode.pattern import tolerances as tol
from dresscode.pattern.core import Edge, Panel, Pattern
from dresscode.pattern.draw import SheetLayout, pattern_to_svg, sheet_frame
from dresscode.pattern.spec import load_pattern, pattern_from_spec
from dresscode.pattern.validate import DEFAULT_VALIDATION, ValidationConfig, find_problems

REPO = Path(__file__).resolve().parents[2]


# --- spec builders --------------------------------------------------------------------------------

def _polygon(n: int, radius: float = 30.0) -> list[list[float]]:
    """A regular n-gon, counter-clockwise (cm)."""
    a = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    return [[float(x), float(y)] for x, y in zip(radius * np.cos(a), radius * np.sin(a))]


def _panel(vertices, *, translation=(0.0, 0.0, 0.0), rotation=(0.0, 0.0, 0.0)) -> dict:
    n = len(vertices)
    return {"vertices": [list(v) for v in vertices], "edges": [{"endpoints": [i, (i + 1) % n]} for i in range(n)],
            "translation": list(translation), "rotation": list(rotation)}


def _square(size: float = 40.0, **placement) -> dict:
    return _panel([[0, 0], [size, 0], [size, size], [0, size]], **placement)


def _spec(panels: dict, stitches: list | None = None) -> dict:
    return {"pattern": {"panels": panels, "stitches": stitches or []},
            "properties": {"units_in_meter": 100, "curvature_coords": "relative"}}


def _two_squares(size: float = 40.0) -> dict:
    return _spec({"front": _square(size, translation=(-size / 2, 0, 15)),
                  "back": _square(size, translation=(-size / 2, 0, -15))},
                 [[{"panel": "front", "edge": 1}, {"panel": "back", "edge": 3}]])


def _write(tmp_path: Path, spec: dict, name: str = "garment.json") -> Path:
    path = tmp_path / name
    path.write_text(json.dumps(spec, allow_nan=True))
    return path


def _first_problem(path: Path) -> PatternError:
    """The PatternError that reading or validating ``path`` gives (reading first)."""
    try:
        problems = find_problems(load_pattern(path), first_only=True)
    except PatternError as err:
        return err
    assert problems, f"{path.name} passed validation"
    return problems[0]


def _names(err: PatternError, path: Path, *, kind: str, panel: str | None, limit: str, edge: int | None = None):
    message = str(err)
    assert err.kind == kind, message
    assert message.startswith(str(path)), message
    assert "\n" not in message
    if panel is not None:
        assert f"panel '{panel}'" in message, message
    if edge is not None:
        assert f"edge {edge}" in message, message
    assert limit in message, message


# --- 1. physical plausibility limits --------------------------------------------------------------

def test_limits_are_named_constants_of_the_validation_config():
    cfg = DEFAULT_VALIDATION
    assert (cfg.max_panel_extent_cm, cfg.max_coordinate_cm) == (tol.MAX_PANEL_EXTENT_CM, tol.MAX_COORDINATE_CM) \
        == (500.0, 1000.0)
    assert (cfg.max_panels, cfg.max_panel_vertices, cfg.max_vertices) == (100, 1000, 20_000)
    assert (cfg.max_panel_edges, cfg.max_edges, cfg.max_stitches) == (1000, 20_000, 10_000)
    assert cfg.max_rotation_deg == tol.MAX_ROTATION_DEG


def test_a_panel_800_km_wide_is_refused_naming_file_panel_and_limit(tmp_path):
    spec = _two_squares()
    spec["pattern"]["panels"]["front"]["vertices"][1][0] = 8e7  # 800 km
    spec["pattern"]["panels"]["front"]["vertices"][2][0] = 8e7
    path = _write(tmp_path, spec)
    _names(_first_problem(path), path, kind="panel_too_large", panel="front", limit="500 cm")


@pytest.mark.parametrize("where, value, kind, limit", [
    ("vertex", 1e30, "panel_too_large", "500 cm"),       # coordinates of 1e30 cm
    ("vertex", 1e200, "panel_too_large", "500 cm"),      # an edge of infinite length (its square overflows)
    ("offset", 5e3, "out_of_range", "1000 cm"),          # a panel of 40 cm, 50 m from its origin
    ("translation", 1e30, "out_of_range", "1000 cm"),
    ("placed", 990.0, "out_of_range", "1000 cm"),        # inside the range in its panel, outside once placed
    ("rotation", 1e30, "out_of_range", "720 degrees"),
])
def test_coordinates_past_the_range_are_refused(tmp_path, where, value, kind, limit):
    spec = _two_squares()
    front = spec["pattern"]["panels"]["front"]
    if where == "vertex":
        front["vertices"][2] = [value, value]
    elif where == "offset":
        front["vertices"] = [[x + value, y] for x, y in front["vertices"]]
    elif where == "translation":
        front["translation"][1] = value
    elif where == "placed":
        front["translation"] = [value, value, 0.0]
    else:
        front["rotation"][0] = value
    path = _write(tmp_path, spec)
    _names(_first_problem(path), path, kind=kind, panel="front", limit=limit,
           edge=1 if where == "offset" else None)  # the farthest vertex, 1, starts edge 1


def test_every_length_of_a_valid_pattern_is_finite_and_bounded(tmp_path):
    spec = _two_squares(size=tol.MAX_PANEL_EXTENT_CM)  # as large as a panel may be
    pattern = load_pattern(_write(tmp_path, spec))
    assert find_problems(pattern) == []
    lengths = np.concatenate([p.edge_lengths for p in pattern.panels.values()])
    assert np.isfinite(lengths).all() and lengths.max() <= tol.MAX_PANEL_EXTENT_CM * 2 ** 0.5


@pytest.mark.parametrize("count, kind, limit", [
    ("panels", "too_many_panels", "100"),
    ("panel_vertices", "too_many_vertices", "1000"),
    ("vertices", "too_many_vertices", "20000"),
    ("stitches", "too_many_stitches", "10000"),
])
def test_counts_past_the_limits_are_refused_when_read(tmp_path, count, kind, limit):
    if count == "panels":
        spec = _spec({f"p{k}": _square(translation=(0, 0, k)) for k in range(101)})
    elif count == "panel_vertices":
        spec = _spec({"front": _panel(_polygon(1001, 200.0))})
    elif count == "vertices":
        spec = _spec({f"p{k}": _panel(_polygon(1000, 200.0), translation=(0, 0, k)) for k in range(21)})
    else:
        spec = _spec({"front": _panel(_polygon(1000, 200.0)), "back": _panel(_polygon(1000, 200.0))})
        spec["pattern"]["stitches"] = [[{"panel": "front", "edge": k % 1000}, {"panel": "back", "edge": k % 1000}]
                                       for k in range(10_001)]
    path = _write(tmp_path, spec)
    started = time.perf_counter()
    with pytest.raises(PatternError) as info:
        load_pattern(path)
    assert time.perf_counter() - started < 5.0
    _names(info.value, path, kind=kind, panel="front" if count == "panel_vertices" else None, limit=limit)


def test_counts_of_patterns_made_in_memory_are_validated_too():
    n = 1001
    panel = Panel("big", tuple(map(tuple, _polygon(n, 200.0))), tuple(Edge(i, (i + 1) % n) for i in range(n)))
    problems = find_problems(Pattern("big", {"big": panel}, source="made.json"))
    assert [p.kind for p in problems] == ["too_many_vertices"] and "1000" in str(problems[0])


def _garmentcode_square(curvature: dict) -> dict:
    spec = _two_squares()
    spec["pattern"]["panels"]["front"]["edges"][2]["curvature"] = curvature
    return spec


@pytest.mark.parametrize("curvature, limit", [
    ({"type": "circle", "params": [1e12, 0, 1]}, "10000 cm"),      # was a ValueError (collinear points)
    ({"type": "circle", "params": [1e200, 1, 1]}, "10000 cm"),     # was a NaN control point
    ({"type": "cubic", "params": [[0.3, 1e30], [0.7, 0.2]]}, "5"),  # was a 1e31 cm control point
    ({"type": "cubic", "params": [[-40.0, 0.1], [0.7, 0.2]]}, "5"),
    ({"type": "circle", "params": [300.0, 1, 0]}, "500 cm"),       # a large arc 6 m high on a 40 cm edge
])
def test_circle_and_cubic_edges_past_the_limits_are_refused(tmp_path, curvature, limit):
    path = _write(tmp_path, _garmentcode_square(curvature))
    with pytest.raises(PatternError) as info:
        load_pattern(path)
    _names(info.value, path, kind="bad_curvature", panel="front", edge=2, limit=limit)


def test_a_curved_edge_longer_than_a_panel_may_be_is_refused_before_it_is_converted(tmp_path):
    spec = _garmentcode_square({"type": "cubic", "params": [[0.2, 4.9], [0.8, -4.9]]})
    spec["pattern"]["panels"]["front"]["vertices"] = [[0, 0], [40, 0], [4e7, 4e7], [0, 40]]  # a 400 km curve
    path = _write(tmp_path, spec)
    started = time.perf_counter()
    with pytest.raises(PatternError) as info:
        load_pattern(path)
    assert time.perf_counter() - started < 0.5  # converting it took 0.4 s per edge (the whole file: seconds)
    _names(info.value, path, kind="panel_too_large", panel="front", edge=2, limit="500 cm")


def test_a_circle_on_a_zero_length_chord_is_refused(tmp_path):
    spec = _garmentcode_square({"type": "circle", "params": [5.0, 0, 1]})
    spec["pattern"]["panels"]["front"]["vertices"][3] = [40.0, 40.0]  # edge 2 runs from vertex 2 to itself
    path = _write(tmp_path, spec)
    with pytest.raises(PatternError) as info:
        load_pattern(path)
    _names(info.value, path, kind="bad_curvature", panel="front", edge=2, limit="zero-length chord")


def test_a_file_of_more_curved_edges_than_the_limit_is_refused(tmp_path):
    n = tol.MAX_CURVED_EDGES + 1
    panel = _panel(_polygon(n, 100.0))
    for edge in panel["edges"]:
        edge["curvature"] = {"type": "circle", "params": [40.0, 0, 1]}
    path = _write(tmp_path, _spec({"front": panel}))
    started = time.perf_counter()
    with pytest.raises(PatternError) as info:
        load_pattern(path)
    assert time.perf_counter() - started < 1.0
    _names(info.value, path, kind="too_many_curves", panel=None, limit=str(tol.MAX_CURVED_EDGES))


def test_curved_edges_convert_in_bounded_time(tmp_path):
    """Wild (still legal) cubic and circle edges: each converts in well under a second."""
    spec = _two_squares(size=400.0)
    edges = spec["pattern"]["panels"]["front"]["edges"]
    edges[0]["curvature"] = {"type": "cubic", "params": [[0.2, 4.9], [0.8, -4.9]]}  # needs the 64 segments
    edges[2]["curvature"] = {"type": "circle", "params": [200.0001, 1, 0]}          # a near-full circle
    started = time.perf_counter()
    pattern = load_pattern(_write(tmp_path, spec))
    assert time.perf_counter() - started < 1.0
    assert pattern.notes["curve_conversion"]["converted_edges"] == 2


DRAW_SCRIPT = """
import resource, sys
resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30))   # 3 GB of address space, imports included
from dresscode.errors import PatternError
from dresscode.pattern.draw import contact_sheet, pattern_to_image, save_png
from dresscode.pattern.spec import load_pattern
from dresscode.pattern.validate import find_problems
huge, big = (load_pattern(p) for p in sys.argv[1:3])
try:
    save_png(huge, sys.argv[3])
    print("drawn")
except PatternError as err:
    print("refused", err.kind)
assert find_problems(big) == []
image = pattern_to_image(big)          # 100 panels of 4 m: a sheet of 50 x 30 m at 5 px/cm
contact_sheet([big, big], sys.argv[3])
print(image.width * image.height)
"""


def test_drawing_stays_in_bounded_memory(tmp_path):
    from dresscode.pattern.draw import MAX_SHEET_PIXELS

    huge = _two_squares()
    huge["pattern"]["panels"]["front"]["vertices"][1][0] = 8e7
    huge["pattern"]["panels"]["front"]["vertices"][2][0] = 8e7
    big = _spec({f"p{k}": _square(400.0, translation=(-200, 0, k)) for k in range(100)})
    paths = [_write(tmp_path, huge, "huge.json"), _write(tmp_path, big, "big.json"), tmp_path / "sheet.png"]
    done = subprocess.run([sys.executable, "-c", DRAW_SCRIPT, *map(str, paths)], capture_output=True, text=True,
                          timeout=300, cwd=REPO)
    assert done.returncode == 0, done.stderr[-3000:]
    assert done.stdout.splitlines()[0] == "refused panel_too_large"
    assert int(done.stdout.splitlines()[1]) <= MAX_SHEET_PIXELS


def test_a_sheet_frame_never_exceeds_the_pixel_cap():
    from dresscode.pattern.draw import MAX_SHEET_PIXELS

    layout = SheetLayout("wide", (), (8e7, 40.0), {}, {}, 0)
    frame = sheet_frame(layout, px_per_cm=5.0)
    assert frame.size[0] * frame.size[1] <= MAX_SHEET_PIXELS and frame.px_per_cm < 5.0
    assert sheet_frame(SheetLayout("small", (), (200.0, 100.0), {}, {}, 0), px_per_cm=5.0).px_per_cm == 5.0
    with pytest.raises(ValueError, match="pixels"):
        sheet_frame(layout, size=(1 << 16, 1 << 16))


# --- 2. validation memory is linear in the vertex count -------------------------------------------

def _ngon_pattern(n: int, radius: float = 200.0) -> Pattern:
    v = tuple(map(tuple, _polygon(n, radius)))
    return Pattern("big", {"big": Panel("big", v, tuple(Edge(i, (i + 1) % n) for i in range(n)))}, source="big.json")


RAISED = dict(max_panel_vertices=10 ** 6, max_panel_edges=10 ** 6, max_vertices=10 ** 6, max_edges=10 ** 6)


@pytest.mark.parametrize("n, limits, peak_mb", [(1000, {}, 4.0), (10_000, RAISED, 24.0)])
def test_validation_memory_is_linear_in_the_vertex_count(n, limits, peak_mb):
    pattern, config = _ngon_pattern(n), ValidationConfig(**limits)
    tracemalloc.start()
    started = time.perf_counter()
    try:
        problems = find_problems(pattern, config)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert problems == []
    assert peak < peak_mb * 2 ** 20, f"{peak / 2 ** 20:.1f} MB"  # was 16 MB at 1,000 vertices, 4.8 GB at 10,000
    assert time.perf_counter() - started < 10.0


def _dense_reference(pattern: Pattern, cfg: ValidationConfig = DEFAULT_VALIDATION) -> tuple | None:
    """The first repeated vertex, else the first crossing, by the all-pairs test (small patterns only).

    The tolerance of the crossing test takes the extent of the whole outline up to 256 points, else
    of each panel."""
    starts, group = [], []
    for k, p in enumerate(pattern.panels.values()):
        starts += [p.vertices[e.start] for e in p.edges]
        group += [k] * len(p.edges)
    pts, group = np.asarray(starts, dtype=np.float64), np.asarray(group)
    d = np.linalg.norm(pts[:, None, :] - pts[None, :, :], axis=-1)
    d[group[:, None] != group[None, :]] = np.inf
    np.fill_diagonal(d, np.inf)
    close = np.argwhere(d < cfg.repeated_vertex_cm)
    if len(close):
        return ("repeated", *sorted(map(int, close[0])))
    first = np.r_[0, np.nonzero(np.diff(group))[0] + 1]
    nxt = np.arange(len(pts)) + 1
    nxt[np.r_[first[1:], len(pts)] - 1] = first
    a, b = pts, pts[nxt]
    idx = np.arange(len(pts))

    def orient(p, q, r):
        return (q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) - (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0])

    A, B, C, D = a[:, None], b[:, None], a[None, :], b[None, :]
    pairs = ((group[:, None] == group[None, :]) & (idx[:, None] < idx[None, :]) & (nxt[:, None] != idx[None, :])
             & (idx[:, None] != nxt[None, :]))
    for members in ([idx] if len(pts) <= 256 else [idx[group == k] for k in range(group.max() + 1)]):
        scale = max(float(np.ptp(pts[members], axis=0).max()), tol.CROSSING_EXTENT_CM) ** 2 * tol.CROSSING_RELATIVE
        hit = (orient(C, D, A) * orient(C, D, B) < -scale) & (orient(A, B, C) * orient(A, B, D) < -scale) & pairs
        mine = np.zeros(len(pts), dtype=bool)
        mine[members] = True
        hits = np.argwhere(hit & mine[:, None])
        if len(hits):
            return ("crossing", *map(int, hits[0]))
    return None


@pytest.mark.parametrize("seed", range(60))
def test_repeated_vertices_and_crossings_match_the_all_pairs_test(seed):
    """Random straight-edged panels (stars, zigzags, near-duplicate points), small and past 256 points
    (where the k-d tree and the per-panel sweeps take over): the same first problem."""
    rng = np.random.default_rng(seed)
    panels = {}
    for k in range(rng.integers(1, 4)):
        n = int(rng.integers(3, 60 if seed % 3 else 400))
        angle = np.sort(rng.uniform(0, 2 * np.pi, n)) if rng.random() < 0.5 else rng.uniform(0, 2 * np.pi, n)
        radius = rng.uniform(5, 40, n)
        v = np.stack([radius * np.cos(angle), radius * np.sin(angle)], 1)
        if rng.random() < 0.3 and n > 4:  # a vertex onto a non-adjacent one: a repeated vertex, no 0-length edge
            j = int(rng.integers(2, n - 1))
            v[j] = v[int(rng.integers(0, j - 1))] + rng.normal(0, 0.004, 2)
        panels[f"p{k}"] = Panel(f"p{k}", tuple(map(tuple, v.tolist())), tuple(Edge(i, (i + 1) % n) for i in range(n)))
    pattern = Pattern("random", panels)
    found = find_problems(pattern)
    problems = [p for p in found if p.kind in ("repeated_vertex", "self_intersection")]
    earlier = any(p.kind in ("zero_length_edge", "degenerate_panel") for p in found)  # geometry stops there
    expected = None if earlier else _dense_reference(pattern)
    if expected is None:
        assert problems == []
    else:
        assert problems, expected
        err = problems[0]
        names = list(panels)
        offsets = np.cumsum([0] + [len(panels[n].edges) for n in names])
        i, j = expected[1], expected[2]
        if expected[0] == "repeated":
            k = int(np.searchsorted(offsets, j, side="right") - 1)
            assert err.kind == "repeated_vertex" and err.panel == names[k] and err.edge == j - offsets[k]
            assert f"edges {i - offsets[k]} and {j - offsets[k]}" in err.detail
        else:
            k = int(np.searchsorted(offsets, i, side="right") - 1)
            assert err.kind == "self_intersection" and err.panel == names[k] and err.edge == i - offsets[k]
            assert f"edge {i - offsets[k]} crosses edge {j - offsets[k]}" in err.detail


# --- 3. tokenizing loose specs, and a bounded simplifier ------------------------------------------

def test_tokenize_a_dataset_of_loose_specs(tmp_path):
    """Loose specs have no category: the shards carry null, never NaN (ArrowTypeError before)."""
    from dresscode.config import TokenizerConfig
    from dresscode.tokens.pipeline import tokenize_dataset

    build_dataset(["library"], tmp_path / "lib", IngestConfig(per_category=1, contact_sheet_count=2))
    loose = tmp_path / "loose"
    loose.mkdir()
    for f in sorted((resolve_dataset(tmp_path / "lib") / "specs").glob("*.json"))[:6]:
        (loose / f.name).write_bytes(f.read_bytes())
    _write(loose, _spec({"round": _panel(_polygon(200))}), "round.json")  # valid, and 186 edges past K
    build_dataset([str(loose)], tmp_path / "ds", IngestConfig(contact_sheet_count=2))
    report = tokenize_dataset(tmp_path / "ds", tmp_path / "tok", TokenizerConfig())
    assert report["counts"]["garments"] == 6 and report["counts"]["quarantined"] == 1
    assert report["quarantine"][0]["garment_id"] == "round"
    assert "too many edges to simplify" in report["quarantine"][0]["reason"]
    table = pq.read_table(tmp_path / "tok" / report["version"] / "shard-00000.parquet")
    assert table.column("category").null_count == 6
    assert set(report["roundtrip"]) == {"", "all"}


@pytest.mark.timeout(60)
@pytest.mark.parametrize("n", [1000, 3000])
def test_simplifying_a_panel_of_thousands_of_edges_is_bounded(n):
    from dresscode.tokens.codec import TokenError
    from dresscode.tokens.simplify import MAX_SIMPLIFY_MERGES, fit_to_k

    pattern = _ngon_pattern(n)
    started = time.perf_counter()
    with pytest.raises(TokenError, match="too many edges to simplify") as info:
        fit_to_k(pattern)
    assert time.perf_counter() - started < 2.0  # was past 300 s at 3,000 edges
    assert "'big'" in str(info.value) and str(MAX_SIMPLIFY_MERGES) in str(info.value)


def test_simplification_within_the_cap_still_merges():
    """A square whose sides are split into 40 collinear pieces: 26 merges to the 14 edges of the format."""
    from dresscode.tokens.simplify import MAX_SIMPLIFY_MERGES, fit_to_k

    corners = np.array([[0.0, 0.0], [40.0, 0.0], [40.0, 40.0], [0.0, 40.0]])
    v = [tuple(a + (b - a) * k / 10) for a, b in zip(corners, np.roll(corners, -1, axis=0)) for k in range(10)]
    panel = Panel("p", tuple(map(tuple, np.asarray(v).tolist())), tuple(Edge(i, (i + 1) % 40) for i in range(40)))
    fitted, merges = fit_to_k(Pattern("x", {"p": panel}))
    assert merges == 26 <= MAX_SIMPLIFY_MERGES and fitted.panels["p"].edge_count == 14
    assert find_problems(fitted) == []


def test_merging_the_last_edge_with_the_first():
    """The cheapest merge is the pair that wraps around the loop (a KeyError before)."""
    from dresscode.tokens.simplify import fit_to_k

    v = ((20.0, 0.0), (40.0, 0.0), (40.0, 40.0), (0.0, 40.0), (0.0, 0.0))
    fitted, merges = fit_to_k(Pattern("x", {"p": Panel("p", v, tuple(Edge(i, (i + 1) % 5) for i in range(5)))}), k=4)
    assert merges == 1 and fitted.panels["p"].edge_count == 4 and find_problems(fitted) == []


# --- 4. escaping ----------------------------------------------------------------------------------

def test_svg_of_names_with_nul_and_control_characters_is_well_formed(tmp_path):
    spec = _two_squares()
    panels = spec["pattern"]["panels"]
    panels["fr\x00ont\x1b<&>\ufffe"] = panels.pop("front")
    spec["pattern"]["stitches"][0][0]["panel"] = "fr\x00ont\x1b<&>\ufffe"
    pattern = pattern_from_spec(spec, name="garment\x07\ud800")
    svg = pattern_to_svg(pattern)
    root = ET.fromstring(svg.encode("utf-8"))  # a ParseError (and an unencodable surrogate) before
    texts = [t.text for t in root.iter("{http://www.w3.org/2000/svg}text")]
    assert "fr\ufffdont\ufffd<&>\ufffd" in texts
    assert root.find("{http://www.w3.org/2000/svg}title").text == "garment\ufffd\ufffd"


def test_duplicate_json_keys_are_refused_naming_the_key(tmp_path):
    square = json.dumps(_square())
    path = tmp_path / "twice.json"
    path.write_text('{"pattern": {"panels": {"front": %s, "front": %s}, "stitches": []}}' % (square, square))
    with pytest.raises(PatternError) as info:  # the second "front" silently replaced the first before
        load_pattern(path)
    _names(info.value, path, kind="duplicate_key", panel=None, limit="'front'")
    summary = build_dataset([str(path)], tmp_path / "ds", IngestConfig(contact_sheet_count=1))
    assert summary["counts"]["quarantine_reasons"] == {"duplicate_key": 1}


def test_a_template_with_a_key_twice_is_refused_naming_the_file(tmp_path, template_files):
    from dresscode.garments.template import Template

    tee = next(f for f in template_files if f.name == "tee.json")
    text = tee.read_text()
    path = tmp_path / "tee.json"
    path.write_text(text.replace("{", '{"parameters": {}, ', 1))  # a second "parameters" at the top
    with pytest.raises(PatternError, match=r"tee\.json: key 'parameters' occurs twice") as info:
        Template.from_file(path)
    assert info.value.kind == "duplicate_key"


def test_an_error_naming_a_hostile_panel_stays_one_line(tmp_path):
    spec = _two_squares()
    panels = spec["pattern"]["panels"]
    hostile = "front\nmtllib /etc/passwd\x1b[2J"
    panels[hostile] = panels.pop("front")
    panels[hostile]["edges"][1] = {"endpoints": [1, 3]}  # an open loop, reported naming the panel
    spec["pattern"]["stitches"] = []
    path = _write(tmp_path, spec)
    message = str(_first_problem(path))
    assert "\n" not in message and "\x1b" not in message
    assert "front\\nmtllib /etc/passwd\\x1b[2J" in message and str(path) in message


# --- 5. drape validates first and writes only inside --out -----------------------------------------

def _open_loop(spec: dict) -> dict:
    spec["pattern"]["panels"]["front"]["edges"][1] = {"endpoints": [1, 3]}
    return spec


def test_drape_refuses_an_invalid_pattern_before_meshing(tmp_path, monkeypatch):
    import dresscode.drape.run as run
    from dresscode.drape.batch import drape_item, plan_items
    from dresscode.drape.config import DrapeConfig

    def no_simulation(*args, **kwargs):
        raise AssertionError("an invalid pattern reached the simulation")

    monkeypatch.setattr(run, "drape_pattern", no_simulation)
    path = _write(tmp_path, _open_loop(_two_squares()), "open.json")
    (item,) = plan_items(str(path), tmp_path / "out")
    started = time.perf_counter()
    row = drape_item(item, DrapeConfig(), device="cpu")
    assert time.perf_counter() - started < 5.0
    assert not row["ok"] and row["reason"] == "pattern" and "open loop" in row["message"], row
    assert not (tmp_path / "out" / "garment.glb").exists()


def _files_below(folder: Path) -> set[Path]:
    return {p for p in folder.rglob("*") if p.is_file()}


def test_drape_writes_only_inside_out(tmp_path):
    """A dataset made from loose files named ``...json`` and ``x.json``; then one whose manifest says ``..``."""
    from tests.reliability.commands import command_env

    loose = tmp_path / "loose"
    loose.mkdir()
    for name, size in (("...json", 40.0), ("x.json", 50.0)):
        _write(loose, _two_squares(size), name)
    build_dataset([str(loose)], tmp_path / "ds", IngestConfig(contact_sheet_count=1))
    vdir = resolve_dataset(tmp_path / "ds")
    ids = sorted(pq.read_table(vdir / "manifest.parquet").column("garment_id").to_pylist())
    assert len(ids) == 2 and "x" in ids
    for gid in ids:  # edited after ingest: drape must validate what it reads
        _write(vdir / "specs", _open_loop(_two_squares()), f"{gid}.json")
    out = tmp_path / "OUT"
    (out / "run").mkdir(parents=True)
    env = command_env(tmp_path / "prefect")
    before = _files_below(tmp_path) - _files_below(out)

    def drape(source):
        return subprocess.run([sys.executable, "-m", "dresscode.cli", "drape", str(source), "--out",
                               str(out / "run"), "--no-orchestrator", "--device", "cpu"],
                              cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)

    done = drape(vdir)
    assert done.returncode == 1, done.stderr[-3000:]
    assert "failed as pattern: 2" in done.stdout
    rows = pq.read_table(out / "run" / "drape_manifest.parquet").to_pylist()
    assert sorted(r["garment_id"] for r in rows) == ids and all(r["reason"] == "pattern" for r in rows)

    table = pq.read_table(vdir / "manifest.parquet")
    table = table.set_column(table.schema.get_field_index("garment_id"), "garment_id",
                             pa.array(["..", *table.column("garment_id").to_pylist()[1:]]))
    pq.write_table(table, vdir / "manifest.parquet")
    done = drape(vdir)
    last = done.stderr.strip().splitlines()[-1]  # after the progress bars: one line naming the id
    assert done.returncode == 2 and "Traceback" not in done.stderr, done.stderr[-3000:]
    assert last.startswith("dresscode drape: error: ") and "garment id '..'" in last, last
    written = _files_below(tmp_path) - before - {vdir / "manifest.parquet"}
    outside = {p for p in written if out / "run" not in p.parents and not p.is_relative_to(tmp_path / "prefect")}
    assert outside == set(), sorted(outside)
    assert not (out / "stats.json").exists()

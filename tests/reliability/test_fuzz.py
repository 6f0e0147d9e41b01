"""A fuzzer of sewing-pattern specs: hostile mutations of real ones through every step that reads them.

Each example takes a real spec (a sample of every library template, the 23 2021 templates, the 4
GarmentCode patterns) and applies one to three mutations: huge, tiny, NaN and infinite numbers,
wrong types, missing keys, deep nesting, a panel twice under one name, 0-length edges, open loops,
thousands of vertices, unicode / NUL / empty names, stitches to missing edges, wild curves and
placements, broken bytes. The file then goes through

- reading and validation (:func:`load_pattern`, :func:`find_problems` in both modes): only
  :class:`PatternError` may come out, and the first problem of both modes is the same;
- drawing (SVG, parsed back as XML, and a PNG thumbnail): only :class:`PatternError`;
- tokenizing a valid pattern (:func:`fit_to_k`, then :func:`encode_pattern`): only :class:`TokenError`,
  the tokenizer's quarantine;
- ingest of the one file (:func:`process_item`): it never raises; the garment is kept exactly when
  it is valid, or quarantined with a kind ("error", an unexpected exception, never);
- and, a dozen at a time, ingest of a folder (:func:`build_dataset`): every file is kept, quarantined
  or a duplicate, none lost, and the contact sheet of the kept ones is drawn.

Every example must finish within the hypothesis deadline (2 s) and add at most ``MEMORY_LIMIT_MB``
to the process at its peak (the resident high-water mark, reset before each example; the machines
have 24 GB and run several suites).

Tiers: the quick tier (``QUICK_EXAMPLES`` files, ``QUICK_BATCHES`` folders, derandomized) runs in
every test run in under a minute; the full tier (``FULL_EXAMPLES`` and ``FULL_BATCHES``,
``@pytest.mark.fuzz``) runs only with ``DRESSCODE_FUZZ=full`` and prints what it saw (to
``$DRESSCODE_FUZZ_REPORT`` too, when set): examples, how each ended, the slowest and largest example,
the batches' items.
"""

from __future__ import annotations

import contextlib
import copy
import hashlib
import json
import math
import os
import tempfile
import time
import tracemalloc
import types
import xml.etree.ElementTree as ET
from collections import Counter
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dresscode.config import IngestConfig
from dresscode.data.ingest import build_dataset, process_item, resolve_dataset
from dresscode.data.sources import IngestItem, ItemKind
from dresscode.errors import PatternError
from dresscode.pattern.draw import THUMBNAIL_STYLE, pattern_to_image, pattern_to_svg
from dresscode.pattern.spec import load_pattern, pattern_from_spec, pattern_to_spec
from dresscode.pattern.validate import find_problems
from dresscode.tokens.codec import TokenError, encode_pattern, pattern_features
from dresscode.tokens.simplify import fit_to_k
from dresscode.tokens.stats import fit_stats

QUICK_EXAMPLES = 200
QUICK_BATCHES = 4
FULL_EXAMPLES = 10_000
FULL_BATCHES = 300
DEADLINE_MS = 2000
MEMORY_LIMIT_MB = 256
FULL = os.environ.get("DRESSCODE_FUZZ") == "full"


# --- base specs ------------------------------------------------------------------------------------

def real_bases(shared_data: Path) -> list[dict]:
    """Real specs as dicts: one sample of every library template, the 2021 templates, GarmentCode's."""
    from dresscode.garments.library import templates_for
    from dresscode.garments.template import Template

    rng = np.random.default_rng(0)
    out = [pattern_to_spec(Template.from_spec(spec, name=name).sample(rng).pattern)
           for name, spec in templates_for().items()]
    files = sorted((shared_data / "templates-2021").glob("*/*.json"))
    files += sorted((shared_data / "specs-garmentcode").glob("*_specification.json"))
    return out + [json.loads(f.read_text()) for f in files]


def base_stats(bases: list[dict]):
    """Normalisation statistics of the bases that fit the token format."""
    features = []
    for spec in bases:
        try:
            features.append(pattern_features(fit_to_k(pattern_from_spec(copy.deepcopy(spec), source="base"))[0]))
        except (PatternError, TokenError):
            pass
    return fit_stats(features)


@pytest.fixture(scope="module")
def bases(shared_data) -> list[dict]:
    return real_bases(shared_data)


@pytest.fixture(scope="module")
def stats(bases):
    return base_stats(bases)


# --- mutations ---------------------------------------------------------------------------------------

HOSTILE_NUMBERS = st.one_of(
    st.sampled_from([math.nan, math.inf, -math.inf, 1e30, -1e30, 1e200, 1.7e308, 5e-324, 0.0, -0.0, 1e-9,
                     10 ** 400, 2 ** 64, -1, 1e6, 8e7, 999.0, 1001.0, 720.5, True, 3]),
    st.floats(allow_nan=True, allow_infinity=True))
HOSTILE_NAMES = st.one_of(
    st.sampled_from(["\x00", "a\x00b", "\ud800", "\udcff\ud800x", "", " ", "..", "../../x", "x" * 10_000, "\u202egnp",
                     "<&>\"'", "line\nbreak", "\ufeff", "\U0001F9F5" * 40, "名前", "front"]),
    st.text(max_size=20))
ANY_VALUE = st.one_of(st.none(), st.booleans(), st.integers(-5, 5), HOSTILE_NUMBERS, st.text(max_size=5),
                      st.lists(st.integers(-3, 3), max_size=3), st.dictionaries(st.text(max_size=3), st.integers(), max_size=2))


def _paths(node, path=()):
    """Every (container, key) below ``node``, depth first."""
    items = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else ()
    for key, child in items:
        yield node, key, path + (key,)
        yield from _paths(child, path + (key,))


def _pick(draw, spec, want=lambda value: True):
    """A (container, key) of the spec whose value satisfies ``want``, or None."""
    found = [(c, k) for c, k, _ in _paths(spec) if want(c[k])]
    return found[draw(st.integers(0, len(found) - 1))] if found else None


def _panels(spec) -> dict:
    body = spec.get("pattern") if isinstance(spec, dict) else None
    panels = body.get("panels") if isinstance(body, dict) else None
    return panels if isinstance(panels, dict) and panels else {}


def _panel(draw, spec):
    panels = _panels(spec)
    if not panels:
        return None, None
    name = draw(st.sampled_from(sorted(panels)))
    return name, panels[name]


def _loop(panel) -> tuple[list, list] | None:
    v, e = (panel.get("vertices"), panel.get("edges")) if isinstance(panel, dict) else (None, None)
    return (v, e) if isinstance(v, list) and isinstance(e, list) and v and e else None


def m_number(draw, spec, text_ops):
    """A number anywhere becomes a hostile one."""
    found = _pick(draw, spec, lambda x: isinstance(x, (int, float)) and not isinstance(x, bool))
    if found:
        found[0][found[1]] = draw(HOSTILE_NUMBERS)


def m_type(draw, spec, text_ops):
    """A value anywhere becomes a value of another type."""
    found = _pick(draw, spec)
    if found:
        found[0][found[1]] = draw(ANY_VALUE)


def m_delete(draw, spec, text_ops):
    """A key anywhere goes missing."""
    found = _pick(draw, spec, lambda x: isinstance(x, dict) and x)
    if found:
        node = found[0][found[1]]
        del node[draw(st.sampled_from(sorted(node)))]


def m_deep(draw, spec, text_ops):
    """A value anywhere becomes a list nested hundreds or thousands deep."""
    found = _pick(draw, spec)
    depth = draw(st.sampled_from([10, 300, 990, 5000, 100_000]))
    if found:
        found[0][found[1]] = "@@DEEP@@"
        text_ops.append(lambda text: text.replace('"@@DEEP@@"', "[" * depth + "]" * depth, 1))


def m_twice(draw, spec, text_ops):
    """A panel (or a stitch, or panel_order) named twice."""
    name, panel = _panel(draw, spec)
    if name is None:
        return
    how = draw(st.sampled_from(["key", "order", "stitch"]))
    if how == "key":  # JSON text with the panel's key twice in one object
        copy_text = json.dumps(name) + ": " + json.dumps(panel, allow_nan=True) + ", "
        text_ops.append(lambda text: text.replace('"panels": {', '"panels": {' + copy_text, 1))
    elif how == "order":
        names = list(_panels(spec))
        spec["pattern"]["panel_order"] = names + [name] if draw(st.booleans()) else names[1:]
    else:
        stitches = spec["pattern"].get("stitches")
        if isinstance(stitches, list) and stitches:
            stitches.append(copy.deepcopy(stitches[draw(st.integers(0, len(stitches) - 1))]))


def m_zero_length(draw, spec, text_ops):
    """A vertex moves onto (or next to) the next one."""
    _, panel = _panel(draw, spec)
    loop = _loop(panel)
    if loop and len(loop[0]) > 1:
        v = loop[0]
        i = draw(st.integers(0, len(v) - 1))
        near = v[(i + 1) % len(v)]
        if isinstance(near, list) and all(isinstance(c, (int, float)) for c in near):
            v[i] = [c + draw(st.sampled_from([0.0, 1e-9, 0.004, 0.04])) for c in near]


def m_open_loop(draw, spec, text_ops):
    """An edge ends somewhere else."""
    _, panel = _panel(draw, spec)
    loop = _loop(panel)
    if loop:
        v, e = loop
        edge = e[draw(st.integers(0, len(e) - 1))]
        if isinstance(edge, dict) and isinstance(edge.get("endpoints"), list) and len(edge["endpoints"]) == 2:
            edge["endpoints"][1] = draw(st.integers(-2, len(v) + 2))


def m_many_vertices(draw, spec, text_ops):
    """A panel becomes a polygon of hundreds or thousands of vertices (a star when it zigzags)."""
    _, panel = _panel(draw, spec)
    if not isinstance(panel, dict):
        return
    n = draw(st.sampled_from([40, 300, 999, 1000, 1001, 2500, 5000]))
    radius = draw(st.sampled_from([0.005, 30.0, 240.0, 600.0]))
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    r = radius * (1 + 0.3 * (np.arange(n) % 2)) if draw(st.booleans()) else np.full(n, radius)
    panel["vertices"] = [[float(x), float(y)] for x, y in zip(r * np.cos(a), r * np.sin(a))]
    panel["edges"] = [{"endpoints": [i, (i + 1) % n]} for i in range(n)]


def m_many_panels(draw, spec, text_ops):
    """A panel is copied under new names, up to past the panel limit (fewer copies of a large panel: the
    files stay within a few MB, which read in well under the deadline)."""
    name, panel = _panel(draw, spec)
    if name is not None:
        large = isinstance(panel, dict) and len(panel.get("vertices") or ()) > 100
        for k in range(draw(st.sampled_from([1, 20] if large else [1, 20, 101]))):
            spec["pattern"]["panels"][f"{name}_copy{k}"] = copy.deepcopy(panel)


def m_subdivide(draw, spec, text_ops):
    """An edge is cut into many collinear pieces."""
    _, panel = _panel(draw, spec)
    loop = _loop(panel)
    if not loop:
        return
    v, e = loop
    k = draw(st.integers(0, len(e) - 1))
    edge, m = e[k], draw(st.sampled_from([2, 50, 600, 1200]))
    try:
        i, j = edge["endpoints"]
        a, b = np.asarray(v[i], dtype=float), np.asarray(v[j], dtype=float)
    except (TypeError, ValueError, KeyError, IndexError):
        return
    first = len(v)
    v.extend([list(map(float, a + (b - a) * t / m)) for t in range(1, m)])
    ends = [i, *range(first, first + m - 1), j]
    e[k:k + 1] = [{"endpoints": [s, t]} for s, t in zip(ends[:-1], ends[1:])]


def m_rename(draw, spec, text_ops):
    """A panel gets a hostile name, in its stitches and panel_order too."""
    name, panel = _panel(draw, spec)
    if name is None:
        return
    new = draw(HOSTILE_NAMES)
    panels = _panels(spec)
    spec["pattern"]["panels"] = {new if k == name else k: p for k, p in panels.items()}
    for s in spec["pattern"].get("stitches") or []:
        for loc in s if isinstance(s, list) else []:
            if isinstance(loc, dict) and loc.get("panel") == name:
                loc["panel"] = new
    order = spec["pattern"].get("panel_order")
    if isinstance(order, list):
        spec["pattern"]["panel_order"] = [new if p == name else p for p in order]


def m_bad_stitch(draw, spec, text_ops):
    """A stitch to a missing edge or panel, an edge to itself, or many stitches."""
    names = sorted(_panels(spec))
    stitches = spec["pattern"].get("stitches") if isinstance(spec.get("pattern"), dict) else None
    if not names or not isinstance(stitches, list):
        return
    a = {"panel": draw(st.sampled_from(names)), "edge": draw(st.sampled_from([0, 1, -1, 99, 10 ** 6]))}
    b = draw(st.sampled_from([a, {"panel": "nowhere", "edge": 0}, {"panel": draw(st.sampled_from(names)), "edge": 2}]))
    stitches.extend([[a, b]] * draw(st.sampled_from([1, 1, 3, 12_000])))


def m_curve(draw, spec, text_ops):
    """An edge gets a wild curve: a huge quadratic, a cubic or a circle past the limits, an unknown type."""
    _, panel = _panel(draw, spec)
    loop = _loop(panel)
    if not loop:
        return
    edge = loop[1][draw(st.integers(0, len(loop[1]) - 1))]
    if not isinstance(edge, dict):
        return
    big = draw(st.sampled_from([0.3, 4.9, 5.1, 40.0, 1e12, -1e200, math.nan]))
    edge["curvature"] = draw(st.sampled_from([
        [0.5, big], {"type": "quadratic", "params": [[0.5, big]]},
        {"type": "cubic", "params": [[0.2, big], [0.8, -big]]}, {"type": "cubic", "params": [[big, 0.1], [0.8, 0.2]]},
        {"type": "circle", "params": [abs(big) if big == big else big, 1, 0]}, {"type": "circle", "params": [big, 0, 1]},
        {"type": "spline", "params": []}, {"type": "circle", "params": "r"}]))


def m_placement(draw, spec, text_ops):
    """A panel moves or turns far away."""
    _, panel = _panel(draw, spec)
    if isinstance(panel, dict):
        key = draw(st.sampled_from(["translation", "rotation"]))
        panel[key] = [draw(HOSTILE_NUMBERS) for _ in range(3)]


def m_scale(draw, spec, text_ops):
    """Every coordinate is scaled (800 km wide, or a micrometre), or the units are hostile."""
    if draw(st.booleans()):
        props = spec.setdefault("properties", {}) if isinstance(spec, dict) else {}
        if isinstance(props, dict):
            props["units_in_meter"] = draw(st.one_of(HOSTILE_NUMBERS, ANY_VALUE))
        return
    factor = draw(st.sampled_from([1e-6, 1e3, 2e6, 1e300]))
    for panel in _panels(spec).values():
        loop = _loop(panel)
        if loop:
            panel["vertices"] = [[c * factor for c in v] if isinstance(v, list) and
                                 all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in v) else v
                                 for v in loop[0]]


def m_bytes(draw, spec, text_ops):
    """The file's bytes break: cut short, not UTF-8, a byte-order mark, empty, another JSON value."""
    how = draw(st.sampled_from(["cut", "latin1", "bom", "empty", "list", "nul"]))
    at = draw(st.floats(0, 1))
    text_ops.append({"cut": lambda t: t[:int(len(t) * at)], "latin1": lambda t: t.replace('"', '"\udcff', 1),
                     "bom": lambda t: "\ufeff" + t, "empty": lambda t: "", "list": lambda t: "[" + t + "]",
                     "nul": lambda t: t.replace(",", ",\x00", 1)}[how])


MUTATIONS = (m_number, m_type, m_delete, m_deep, m_twice, m_zero_length, m_open_loop, m_many_vertices, m_many_panels,
             m_subdivide, m_rename, m_bad_stitch, m_curve, m_placement, m_scale, m_bytes)


@st.composite
def hostile_specs(draw, bases: list[dict]) -> tuple[bytes, str]:
    """(file bytes, the names of the mutations applied)."""
    spec = copy.deepcopy(draw(st.sampled_from(bases)))
    ops = draw(st.lists(st.sampled_from(MUTATIONS), min_size=1, max_size=3))
    text_ops: list = []
    for op in ops:
        op(draw, spec, text_ops)
    text = json.dumps(spec, allow_nan=True)
    for op in text_ops:
        text = op(text)
    return text.encode("utf-8", "surrogateescape"), "+".join(op.__name__[2:] for op in ops)


# --- the properties ----------------------------------------------------------------------------------

def through_every_step(data: bytes, folder: Path, stats) -> str:
    """Read, validate, draw, tokenize and ingest one spec file; the outcome, e.g. ``"invalid:open_loop"``."""
    path = folder / "garment.json"
    path.write_bytes(data)
    ingest_row = _ingest(path, folder)
    try:
        pattern = load_pattern(path)
    except PatternError as err:
        outcome = f"unreadable:{err.kind}"
    else:
        problems = find_problems(pattern)
        first = find_problems(pattern, first_only=True)
        assert all(isinstance(p, PatternError) for p in problems + first)
        assert [str(p) for p in first] == [str(p) for p in problems[:1]]
        _draw(pattern)
        outcome = f"invalid:{first[0].kind}" if first else _tokenize(pattern, stats)
    kept = ingest_row["quarantine_kind"] is None
    assert ingest_row["quarantine_kind"] != "error", ingest_row["quarantine_reason"]
    assert kept == (outcome.startswith(("valid", "token:"))), (outcome, ingest_row)
    if kept:
        assert find_problems(load_pattern(folder / "specs" / "fuzz.json")) == []
    return outcome


def _ingest(path: Path, folder: Path) -> dict:
    item = IngestItem("fuzz", str(folder), ItemKind.FILE, None, None, path=str(path),
                      sha256=hashlib.sha256(path.read_bytes()).hexdigest())
    (folder / "specs" / "fuzz.json").unlink(missing_ok=True)
    return process_item(item, IngestConfig(), folder / "specs")  # never raises: a row, kept or quarantined


def _draw(pattern) -> None:
    try:
        ET.fromstring(pattern_to_svg(pattern, scale_px_per_cm=1.0).encode("utf-8"))
        pattern_to_image(pattern, size=(96, 96), style=THUMBNAIL_STYLE)
    except PatternError:
        pass


def _tokenize(pattern, stats) -> str:
    try:
        fitted, _ = fit_to_k(pattern)
        encode_pattern(fitted, stats)
    except TokenError as err:
        return "token:" + ("too many edges to simplify" if "too many edges" in str(err) else
                           "cannot be simplified" if "cannot be simplified" in str(err) else "format")
    return "valid"


class Tally:
    """What the examples did: outcomes, ingest quarantine kinds, the slowest and largest example, and
    the batches' items (planned, kept, quarantined, duplicates, lost)."""

    def __init__(self):
        self.outcomes: Counter = Counter()
        self.mutations: Counter = Counter()
        self.max_seconds = (0.0, "")
        self.max_mb = (0.0, "")
        self.items: Counter = Counter()

    def add(self, outcome: str, mutations: str, seconds: float, mb: float) -> None:
        self.outcomes[outcome] += 1
        for m in mutations.split("+"):
            self.mutations[m] += 1
        self.max_seconds = max(self.max_seconds, (seconds, f"{mutations} -> {outcome}"))
        self.max_mb = max(self.max_mb, (mb, f"{mutations} -> {outcome}"))

    def report(self) -> str:
        items = self.items
        lines = [f"examples: {sum(self.outcomes.values())}",
                 f"max seconds per example: {self.max_seconds[0]:.2f} ({self.max_seconds[1]})",
                 f"max memory per example (resident peak added): {self.max_mb[0]:.1f} MB ({self.max_mb[1]})",
                 f"batches: {items['batches']}, {items['planned']} garments planned: {items['garments']} kept, "
                 f"{items['quarantined']} quarantined, {items['duplicates']} duplicates, {items['lost']} lost",
                 "outcomes (unreadable / invalid: the PatternError kind; token: the tokenizer's quarantine):"]
        lines += [f"  {n:6d}  {k}" for k, n in sorted(self.outcomes.items(), key=lambda kv: (-kv[1], kv[0]))]
        lines += ["mutations: " + ", ".join(f"{k} {n}" for k, n in sorted(self.mutations.items()))]
        return "\n".join(lines)


SETTINGS = dict(database=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                                      HealthCheck.large_base_example, HealthCheck.filter_too_much])


def _fuzz(bases, stats, tmp_path, tally: Tally, *, examples: int, derandomize: bool) -> None:
    """Single files through every step (see the module doc)."""
    (tmp_path / "specs").mkdir(exist_ok=True)

    @settings(max_examples=examples, deadline=DEADLINE_MS if RSS_PEAK else None, derandomize=derandomize,
              **SETTINGS)
    @given(example=hostile_specs(bases))
    def run(example):
        data, mutations = example
        started = time.perf_counter()
        with peak_memory() as peak:
            outcome = through_every_step(data, tmp_path, stats)
        assert peak.mb <= MEMORY_LIMIT_MB, f"{peak.mb:.0f} MB for {mutations} -> {outcome}"
        tally.add(outcome, mutations, time.perf_counter() - started, peak.mb)

    run()


def _status_kb(field: str) -> int:
    with open("/proc/self/status") as status:
        return next(int(line.split()[1]) for line in status if line.startswith(field + ":"))


def _resets_rss_peak() -> bool:
    """Whether Linux lets this process reset its resident-memory high-water mark (``/proc/self/clear_refs``)."""
    try:
        with open("/proc/self/clear_refs", "w") as refs:
            refs.write("5")
        return _status_kb("VmHWM") > 0
    except (OSError, StopIteration):
        return False


RSS_PEAK = _resets_rss_peak()


@contextlib.contextmanager
def peak_memory():
    """The memory one example adds at its peak (``.mb``): the resident high-water mark, reset before it
    (numpy's and every other allocation, at no cost), or where that cannot be reset, tracemalloc's peak
    of Python allocations (which slows allocation-heavy examples fourfold: then without the deadline)."""
    result = types.SimpleNamespace(mb=0.0)
    if RSS_PEAK:
        with open("/proc/self/clear_refs", "w") as refs:
            refs.write("5")
        base = _status_kb("VmRSS")
        yield result
        result.mb = (_status_kb("VmHWM") - base) / 1024
        return
    tracemalloc.start()
    try:
        yield result
        result.mb = tracemalloc.get_traced_memory()[1] / 2 ** 20
    finally:
        tracemalloc.stop()


def _batches(bases, tally: Tally, *, examples: int, derandomize: bool) -> None:
    """Folders of up to 12 hostile files through ``build_dataset``: every planned garment (one per
    file; templates are sampled) is kept, quarantined or a duplicate (none lost), and the contact sheet
    of what was kept is drawn."""

    @settings(max_examples=examples, deadline=None, derandomize=derandomize, **SETTINGS)
    @given(files=st.lists(hostile_specs(bases), min_size=1, max_size=12))
    def run(files):
        with tempfile.TemporaryDirectory() as tmp:
            folder = Path(tmp) / "in"
            folder.mkdir()
            for k, (data, _) in enumerate(files):
                (folder / f"g{k:02d}.json").write_bytes(data)
            summary = build_dataset([str(folder)], Path(tmp) / "out", IngestConfig(chunk_size=4, contact_sheet_count=6))
            vdir = resolve_dataset(Path(tmp) / "out")
            manifest, quarantine = (pq.read_table(vdir / name) for name in ("manifest.parquet", "quarantine.parquet"))
        counts = summary["counts"]
        lost = counts["planned"] - counts["garments"] - counts["quarantined"] - counts["duplicates"]
        assert counts["planned"] >= len(files) and lost == 0, counts  # a folder of 2021 templates is sampled
        assert manifest.num_rows == counts["garments"]
        assert quarantine.num_rows == counts["quarantined"] + counts["duplicates"]
        assert "error" not in counts["quarantine_reasons"], quarantine.to_pylist()
        assert summary["contact_sheet_error"] is None, summary["contact_sheet_error"]
        tally.items.update(batches=1, planned=counts["planned"], garments=counts["garments"],
                           quarantined=counts["quarantined"], duplicates=counts["duplicates"], lost=lost)

    run()


def test_quick_fuzz_of_hostile_specs(bases, stats, tmp_path):
    tally = Tally()
    _fuzz(bases, stats, tmp_path, tally, examples=QUICK_EXAMPLES, derandomize=True)
    _batches(bases, tally, examples=QUICK_BATCHES, derandomize=True)
    assert sum(tally.outcomes.values()) >= QUICK_EXAMPLES // 2  # hypothesis may stop early on a small space
    assert any(k.startswith("valid") for k in tally.outcomes) and any(k.startswith("invalid") for k in tally.outcomes)
    assert tally.items["batches"] >= 1 and tally.items["lost"] == 0


@pytest.mark.fuzz
@pytest.mark.skipif(not FULL, reason=f"the full fuzz tier ({FULL_EXAMPLES} examples) runs only with DRESSCODE_FUZZ=full")
def test_full_fuzz_of_hostile_specs(bases, stats, tmp_path):
    tally = Tally()
    _fuzz(bases, stats, tmp_path, tally, examples=FULL_EXAMPLES, derandomize=False)
    _batches(bases, tally, examples=FULL_BATCHES, derandomize=False)
    report = tally.report()
    print("\n" + report)
    if os.environ.get("DRESSCODE_FUZZ_REPORT"):
        Path(os.environ["DRESSCODE_FUZZ_REPORT"]).write_text(report + "\n")
    assert sum(tally.outcomes.values()) >= FULL_EXAMPLES and tally.items["lost"] == 0

"""Read and write sewing-pattern spec JSON: the 2021 format and the GarmentCode format.

Reading checks structure (keys, types, finite numbers, curvature types, vertex indices, a key that
occurs twice in one object) and raises one :class:`PatternError` naming the file, panel and edge.
It refuses a file past the counts of :mod:`dresscode.pattern.tolerances` (panels, vertices, edges,
stitches, curved edges) before it converts any curve, and circle and cubic edges past their radius
and control-point limits, so that reading stays bounded in time and memory. Geometry checks (closed
loops, self-intersection, stitches ...) live in :mod:`dresscode.pattern.validate`.

Writing always emits the canonical 2021-compatible form: cm (``units_in_meter`` = 100), relative
quadratic curvature as ``[x, y]``, the panel loops as stored. Floats are written with ``repr``
precision, so canonical spec -> JSON -> spec is exact.

GarmentCode's cubic and circular edges become quadratic segments within a tolerance (default
0.1 cm = 1 mm); an edge split into k segments forces its stitch partner to split into the same k
at the same arc-length fractions, so stitches stay 1-to-1. The conversion is recorded in
``Pattern.notes["curve_conversion"]``.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import orjson

from dresscode.errors import PatternError
from dresscode.pattern import geometry as geo
from dresscode.pattern import tolerances as tol
from dresscode.pattern.core import Edge, EdgeRef, Panel, Pattern, Stitch

_PANEL_KEYS = ("vertices", "edges", "translation", "rotation")


# --- reading ------------------------------------------------------------------------------------

def load_pattern(path: str | os.PathLike, *, curve_tolerance: float = tol.CURVE_TOLERANCE_CM) -> Pattern:
    """Read a spec JSON file (2021 or GarmentCode) into a :class:`Pattern`."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise PatternError(f"cannot read: {exc.strerror or exc}", kind="unreadable", source=str(path)) from None
    return pattern_from_spec(parse_spec_json(data, source=str(path)), source=str(path), name=_name_from_path(path),
                             curve_tolerance=curve_tolerance)


def parse_spec_json(data: bytes, *, source: str | None = None):
    """The JSON value of a spec file's bytes; a :class:`PatternError` naming ``source`` for text that is
    not UTF-8, not JSON, nested too deeply, or holds a key twice in one object."""
    try:
        return json.loads(data.decode("utf-8"), object_pairs_hook=unique_keys(source))
    except PatternError:  # a duplicate key
        raise
    except UnicodeDecodeError as exc:
        raise PatternError(f"not UTF-8 text (byte 0x{exc.object[exc.start]:02x} at offset {exc.start})",
                           kind="not_utf8", source=source) from None
    except json.JSONDecodeError as exc:
        raise PatternError(f"invalid JSON at line {exc.lineno} column {exc.colno}: {exc.msg}",
                           kind="invalid_json", source=source) from None
    except RecursionError:
        raise PatternError("nested too deeply to read", kind="too_deep", source=source) from None
    except ValueError as exc:  # an integer of more digits than Python converts
        raise PatternError(f"number out of range ({exc})", kind="overflow", source=source) from None


def unique_keys(source: str | None = None):
    """An ``object_pairs_hook`` for :func:`json.loads`: the object as a dict, or a :class:`PatternError`
    naming a key it holds twice (a JSON reader keeps the last value: a second panel of one name
    silently replaced the first)."""
    def hook(pairs: list) -> dict:
        obj = dict(pairs)
        if len(obj) < len(pairs):
            seen: set = set()
            key = next(k for k, _ in pairs if k in seen or seen.add(k))
            raise PatternError(f"key {key!r} occurs twice in one object", kind="duplicate_key", source=source)
        return obj

    return hook


def _name_from_path(path: Path) -> str:
    stem = path.stem
    if stem == "specification":  # 2021 dataset layout: <type>_<ID>/specification.json
        return path.parent.name
    return stem.removesuffix("_specification")


def _fail(message: str, kind: str, source, panel=None, edge=None):
    raise PatternError(message, kind=kind, source=source, panel=panel, edge=edge)


def _get(obj: dict, key: str, types, source, *, panel=None, edge=None, what: str):
    if not isinstance(obj, dict) or key not in obj:
        _fail(f"missing key '{key}' in {what}", "missing_key", source, panel, edge)
    value = obj[key]
    if not isinstance(value, types) or isinstance(value, bool) and bool not in _as_tuple(types):
        names = "/".join(t.__name__ for t in _as_tuple(types))
        _fail(f"'{key}' in {what} must be {names}, got {type(value).__name__}", "wrong_type", source, panel, edge)
    return value


def _as_tuple(types):
    return types if isinstance(types, tuple) else (types,)


def _numbers(value, count: int | None, source, *, what: str, panel=None, edge=None) -> tuple[float, ...]:
    if not isinstance(value, (list, tuple)) or (count is not None and len(value) != count):
        want = f"a list of {count} numbers" if count else "a list of numbers"
        _fail(f"{what} must be {want}, got {_shown(value, 60)}", "wrong_type", source, panel, edge)
    out = []
    for x in value:
        if isinstance(x, bool) or not isinstance(x, (int, float)):
            _fail(f"{what} must hold numbers, got {_shown(x, 40)}", "wrong_type", source, panel, edge)
        if not _finite(x):
            _fail(f"{what} holds a non-finite value ({_shown(x, 40)})", "non_finite", source, panel, edge)
        out.append(float(x))
    return tuple(out)


def _finite(x: int | float) -> bool:
    """Whether a JSON number is a finite float (an integer past 1e308 is not)."""
    try:
        return math.isfinite(x)
    except OverflowError:
        return False


def _shown(value, limit: int) -> str:
    """The start of a JSON value's text, for messages (its type where it cannot be written)."""
    try:
        return json.dumps(value)[:limit]
    except (RecursionError, ValueError, TypeError):
        return type(value).__name__


def _check_counts(panels_raw: dict, stitches_raw, source) -> None:
    """Refuse a spec past the count limits before anything of it is parsed or converted."""
    limits = [(len(panels_raw), tol.MAX_PANELS, "panels", "too_many_panels", None)]
    vertices = edges = curved = 0
    for pname, praw in panels_raw.items():
        if not isinstance(praw, dict):
            continue  # the panel's own parse names it
        v, e = praw.get("vertices"), praw.get("edges")
        v, e = (len(x) if isinstance(x, list) else 0 for x in (v, e))
        limits += [(v, tol.MAX_PANEL_VERTICES, "vertices", "too_many_vertices", pname),
                   (e, tol.MAX_PANEL_EDGES, "edges", "too_many_edges", pname)]
        vertices, edges = vertices + v, edges + e
        curved += sum(isinstance(x, dict) and isinstance(x.get("curvature"), dict)
                      and x["curvature"].get("type") in ("cubic", "circle") for x in praw["edges"]) if e else 0
    limits += [(vertices, tol.MAX_VERTICES, "vertices in all panels", "too_many_vertices", None),
               (edges, tol.MAX_EDGES, "edges in all panels", "too_many_edges", None),
               (len(stitches_raw) if isinstance(stitches_raw, list) else 0, tol.MAX_STITCHES, "stitches",
                "too_many_stitches", None),
               (curved, tol.MAX_CURVED_EDGES, "cubic and circle edges", "too_many_curves", None)]
    for count, limit, what, kind, pname in limits:
        if count > limit:
            _fail(f"{count} {what}: the limit is {limit}" + (" per panel" if pname is not None else ""),
                  kind, source, pname)


def pattern_from_spec(spec: dict, *, source: str | None = None, name: str | None = None,
                      curve_tolerance: float = tol.CURVE_TOLERANCE_CM) -> Pattern:
    """Parse a spec dict (2021 or GarmentCode) into a :class:`Pattern` in cm."""
    if not isinstance(spec, dict):
        _fail(f"spec must be a JSON object, got {type(spec).__name__}", "wrong_type", source)
    body = _get(spec, "pattern", dict, source, what="spec")
    props = spec.get("properties", {})
    if not isinstance(props, dict):
        _fail("'properties' must be an object", "wrong_type", source)
    units = props.get("units_in_meter", 100)
    if isinstance(units, bool) or not isinstance(units, (int, float)) or not _finite(units) or units <= 0:
        _fail(f"'units_in_meter' must be a positive number, got {units!r}", "wrong_type", source)
    scale = 100.0 / float(units)
    absolute_curvature = props.get("curvature_coords", "relative") == "absolute"
    panels_raw = _get(body, "panels", dict, source, what="'pattern'")
    if not panels_raw:
        _fail("pattern has no panels", "empty_pattern", source)
    _check_counts(panels_raw, body.get("stitches", []), source)

    raw_curves: dict[str, list] = {}
    panel_base: dict[str, dict] = {}
    for pname, praw in panels_raw.items():
        if not isinstance(praw, dict):
            _fail("panel must be an object", "wrong_type", source, pname)
        _writable(pname, "the panel name", source, pname)
        _writable(praw.get("label"), "the panel label", source, pname)
        for key in _PANEL_KEYS:
            _get(praw, key, list, source, panel=pname, what="panel")
        verts_raw = praw["vertices"]
        vertices = [tuple(c * scale for c in _numbers(v, 2, source, what=f"vertex {i}", panel=pname))
                    for i, v in enumerate(verts_raw)]
        translation = tuple(c * scale for c in _numbers(praw["translation"], 3, source, what="translation", panel=pname))
        rotation = _numbers(praw["rotation"], 3, source, what="rotation", panel=pname)
        curves = []
        for ei, eraw in enumerate(praw["edges"]):
            ends = _get(eraw, "endpoints", list, source, panel=pname, edge=ei, what="edge")
            if len(ends) != 2 or not all(isinstance(i, int) and not isinstance(i, bool) for i in ends):
                _fail(f"'endpoints' must be two vertex indices, got {_shown(ends, 40)}", "wrong_type", source, pname, ei)
            for i in ends:
                if not 0 <= i < len(vertices):
                    _fail(f"endpoint {i} is not a vertex (panel has {len(vertices)})", "bad_vertex_index", source, pname, ei)
            curves.append((ends[0], ends[1], _parse_curvature(eraw.get("curvature"), vertices, ends, absolute_curvature,
                                                              scale, source, pname, ei)))
        raw_curves[pname] = curves
        panel_base[pname] = dict(vertices=vertices, translation=translation, rotation=rotation,
                                 label=praw.get("label") if isinstance(praw.get("label"), str) else None)

    stitches = _parse_stitches(body.get("stitches", []), panels_raw, raw_curves, source)
    panel_order = body.get("panel_order")
    if panel_order is not None:
        panel_order = _parse_panel_order(panel_order, panels_raw, source)

    panels, stitches, conversion = _build_panels(raw_curves, panel_base, stitches, curve_tolerance, source)
    extra_props = {k: v for k, v in props.items()
                   if k not in ("units_in_meter", "curvature_coords", "normalize_panel_translation", "normalized_edge_loops")}
    _writable(extra_props, "'properties'", source)
    params = None
    if "parameters" in spec:
        params = {k: spec[k] for k in ("parameters", "parameter_order", "constraints", "constraint_order") if k in spec}
        _writable(params, "the template's parameters", source)
    return Pattern(name=name or "pattern", panels=panels, stitches=tuple(stitches), panel_order=panel_order,
                   source=source, properties=extra_props, parameters=params,
                   notes={"curve_conversion": conversion} if conversion["converted_edges"] else {})


def _parse_panel_order(order, panels_raw: dict, source) -> tuple[str, ...] | None:
    """The spec's ``panel_order``: every panel exactly once; an empty list is no order (None)."""
    if not isinstance(order, list) or not all(isinstance(p, str) for p in order):
        _fail("'panel_order' must be a list of panel names", "wrong_type", source)
    if not order:
        return None
    seen: set[str] = set()
    for p in order:
        if p not in panels_raw:
            _fail(f"'panel_order' names a missing panel '{p}'", "missing_panel", source, p)
        if p in seen:
            _fail(f"'panel_order' names panel '{p}' twice", "bad_panel_order", source, p)
        seen.add(p)
    missing = next((p for p in panels_raw if p not in seen), None)
    if missing is not None:
        _fail(f"'panel_order' leaves out panel '{missing}'", "bad_panel_order", source, missing)
    return tuple(order)


def _writable(value, what: str, source, panel=None) -> None:
    """Refuse what the canonical spec would keep but JSON cannot write (text with a lone surrogate, an
    integer past 64 bits): found when read, not when the garment is written."""
    try:
        orjson.dumps(value)
    except TypeError as exc:  # orjson.JSONEncodeError included
        _fail(f"{what} cannot be written as JSON: {exc}", "unwritable", source, panel)


def _parse_curvature(raw, vertices, ends, absolute: bool, scale: float, source, pname, ei):
    """-> ('line',) | ('quadratic', rel(2,)) | ('cubic', rel c1, rel c2) | ('circle', rel_y)."""
    if raw is None:
        return ("line",)
    start, end = np.asarray(vertices[ends[0]]), np.asarray(vertices[ends[1]])
    if isinstance(raw, list):  # 2021 form: [x, y]
        c = _numbers(raw, 2, source, what="curvature", panel=pname, edge=ei)
        if absolute:
            c = tuple(geo.control_to_relative(start, end, np.asarray(c) * scale))
        return ("quadratic", c)
    if not isinstance(raw, dict):
        _fail(f"curvature must be [x, y] or an object, got {type(raw).__name__}", "wrong_type", source, pname, ei)
    kind = raw.get("type")
    params = raw.get("params")
    chord = float(np.linalg.norm(end - start))
    if kind in ("cubic", "circle") and chord > 2 ** 0.5 * tol.MAX_PANEL_EXTENT_CM:  # refused before converting it
        _fail(f"a {kind} edge {chord:.4g} cm long: a panel is at most {tol.MAX_PANEL_EXTENT_CM:g} cm across",
              "panel_too_large", source, pname, ei)
    if kind == "quadratic":
        if not isinstance(params, list) or len(params) != 1:
            _fail("quadratic curvature needs params [[x, y]]", "wrong_type", source, pname, ei)
        return ("quadratic", _numbers(params[0], 2, source, what="curvature", panel=pname, edge=ei))
    if kind == "cubic":
        return ("cubic", *_cubic_controls(params, source, pname, ei))
    if kind == "circle":
        radius, large, right = _numbers(params, 3, source, what="circle params", panel=pname, edge=ei)
        return ("circle", _circle_height(radius * scale, bool(large), bool(right), start, end, source, pname, ei))
    _fail(f"unknown curvature type {kind!r} (expected quadratic, cubic or circle)", "unknown_curvature", source, pname, ei)


def _cubic_controls(params, source, pname, ei) -> list[tuple[float, float]]:
    """The two relative control points of a GarmentCode cubic edge, within the curvature limit."""
    if not isinstance(params, list) or len(params) != 2:
        _fail("cubic curvature needs params [[x1, y1], [x2, y2]]", "wrong_type", source, pname, ei)
    controls = [_numbers(c, 2, source, what="curvature", panel=pname, edge=ei) for c in params]
    reach = tol.MAX_CURVATURE
    for x, y in controls:
        if abs(y) > reach or not -reach <= x <= 1 + reach:
            _fail(f"cubic control ({x:.4g}, {y:.4g}) is out of range: the limit is {reach:g} chord lengths",
                  "bad_curvature", source, pname, ei)
    return controls


def _circle_height(radius: float, large: bool, right: bool, start, end, source, pname, ei) -> float:
    """The relative height of a GarmentCode circle edge (radius in cm) that is a convertible arc: its
    radius within the limit, on a chord it spans, no higher than a panel may be wide, not flat."""
    chord = float(np.linalg.norm(end - start))
    if not abs(radius) <= tol.MAX_CIRCLE_RADIUS_CM:
        _fail(f"circle radius {radius:.4g} cm: the limit is {tol.MAX_CIRCLE_RADIUS_CM:g} cm",
              "bad_curvature", source, pname, ei)
    if chord == 0.0:
        _fail("circle on a zero-length chord", "bad_curvature", source, pname, ei)
    if radius < chord / 2 - tol.CIRCLE_RADIUS_SLACK_CM:
        _fail(f"circle radius {radius:.3g} cm is shorter than half the chord ({chord / 2:.3g} cm)",
              "bad_curvature", source, pname, ei)
    height = geo.circle_relative_height(chord, radius, large, right)
    if abs(height) * chord > tol.MAX_PANEL_EXTENT_CM:
        _fail(f"circle arc {abs(height) * chord:.4g} cm high: the limit is {tol.MAX_PANEL_EXTENT_CM:g} cm "
              "(a panel's extent)", "bad_curvature", source, pname, ei)
    try:
        geo.circle_through(start, geo.control_to_absolute(start, end, np.array([0.5, height])), end)
    except ValueError:
        _fail(f"circle of radius {radius:.4g} cm on a {chord:.3g} cm chord is too flat to be an arc",
              "bad_curvature", source, pname, ei)
    return height


def _parse_stitches(raw, panels_raw, raw_curves, source) -> list[Stitch]:
    if not isinstance(raw, list):
        _fail("'stitches' must be a list", "wrong_type", source)
    out = []
    for si, s in enumerate(raw):
        if not isinstance(s, list) or len(s) < 2:
            _fail(f"stitch {si} must be a list of two edge locators", "wrong_type", source)
        refs = []
        for loc in s[:2]:
            pname = _get(loc, "panel", str, source, what=f"stitch {si}")
            ei = _get(loc, "edge", int, source, what=f"stitch {si}")
            if pname not in panels_raw:
                _fail(f"stitch {si} names a missing panel", "missing_panel", source, pname)
            if not 0 <= ei < len(raw_curves[pname]):
                _fail(f"stitch {si} names a missing edge (panel has {len(raw_curves[pname])})", "missing_edge",
                      source, pname, ei)
            refs.append(EdgeRef(pname, ei))
        right_wrong = any(x == "right_wrong" for x in s[2:])
        out.append(Stitch(refs[0], refs[1], right_wrong))
    return out


def _segments_for(curve, start, end, count: int):
    """Split one raw curve into ``count`` quadratic segments at equal arc-length fractions.

    Returns (segments as [(p0 abs, rel control or None, p1 abs)], max deviation of the fit)."""
    kind = curve[0]
    if kind == "line":
        pts = [start + (end - start) * j / count for j in range(count + 1)]
        return [(pts[j], None, pts[j + 1]) for j in range(count)], 0.0
    if kind == "quadratic":
        c = geo.control_to_absolute(start, end, np.asarray(curve[1]))
        if count == 1:
            return [(start, tuple(curve[1]), end)], 0.0
        pieces, rest, done = [], (start, c, end), 0.0
        for j in range(1, count):  # peel off equal-length pieces
            frac = (1.0 / count) / (1.0 - done)
            t = geo.quadratic_t_at_length_fraction(*rest, frac)
            a, rest = geo.split_quadratic(*rest, t)
            pieces.append(a)
            done = j / count
        pieces.append(rest)
        return [(p0, tuple(geo.control_to_relative(p0, p1, cc)), p1) for p0, cc, p1 in pieces], 0.0
    if kind == "circle":
        mid = geo.control_to_absolute(start, end, np.array([0.5, curve[1]]))
        segs, dev = geo.arc_segments(start, mid, end, count)
        return [(p0, tuple(geo.control_to_relative(p0, p1, cc)), p1) for p0, cc, p1 in segs], dev
    # cubic: split at equal arc length, fit each piece by one quadratic
    segs, worst = [], 0.0
    for q in _cubic_pieces(curve, start, end, count):
        quads, dev = geo.cubic_to_quadratics(*q, tolerance=np.inf, max_depth=0)
        worst = max(worst, dev)
        p0, cc, p1 = quads[0]
        segs.append((p0, tuple(geo.control_to_relative(p0, p1, cc)), p1))
    segs[0] = (start,) + segs[0][1:]
    segs[-1] = segs[-1][:2] + (end,)
    return segs, worst


def _cubic_pieces(curve, start, end, count: int) -> list[tuple]:
    """A cubic edge cut at ``count`` equal arc-length fractions: the pieces as cubics (p0, c1, c2, p1)."""
    c1 = geo.control_to_absolute(start, end, np.asarray(curve[1]))
    c2 = geo.control_to_absolute(start, end, np.asarray(curve[2]))
    t_dense = np.linspace(0, 1, 513)
    dense = geo.cubic_points(start, c1, c2, end, t_dense)
    cum = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(dense, axis=0), axis=1))])
    cuts = np.interp(np.linspace(0, cum[-1], count + 1), cum, t_dense)
    return [_cubic_subsegment(start, c1, c2, end, t0, t1) for t0, t1 in zip(cuts[:-1], cuts[1:])]


def _cubic_subsegment(p0, c1, c2, p1, t0: float, t1: float):
    """The piece of a cubic between t0 and t1, as a cubic."""
    if t1 < 1.0:
        (p0, c1, c2, p1), _ = geo.split_cubic(p0, c1, c2, p1, t1)
        t0 = t0 / t1 if t1 > 0 else 0.0
    if t0 > 0.0:
        _, (p0, c1, c2, p1) = geo.split_cubic(p0, c1, c2, p1, t0)
    return p0, c1, c2, p1


def _needed_segments(curve, start, end, tolerance: float) -> int:
    """The fewest segments (1 to 64) of :func:`_segments_for` within ``tolerance``; 64 where none is.

    A cubic's count fails at its first piece beyond the tolerance; the pieces are tried worst first,
    by the bound of a one-quadratic fit (it grows with |p1 - 3 c2 + 3 c1 - p0|), so that a curve
    that needs many segments costs one fit per count tried, not one per piece."""
    if curve[0] in ("line", "quadratic"):
        return 1
    if curve[0] == "circle":
        mid = geo.control_to_absolute(start, end, np.array([0.5, curve[1]]))
        return len(geo.arc_to_quadratics(start, mid, end, tolerance=tolerance)[0])
    for count in range(1, 65):
        pieces = sorted(_cubic_pieces(curve, start, end, count),
                        key=lambda q: -float(np.linalg.norm(q[3] - 3 * q[2] + 3 * q[1] - q[0])))
        if all(geo.cubic_to_quadratics(*q, tolerance=np.inf, max_depth=0)[1] <= tolerance for q in pieces):
            return count
    return 64


def _build_panels(raw_curves, panel_base, stitches, tolerance, source):
    counts = {(p, i): _needed_segments(c[2], np.asarray(panel_base[p]["vertices"][c[0]]),
                                       np.asarray(panel_base[p]["vertices"][c[1]]), tolerance)
              for p, curves in raw_curves.items() for i, c in enumerate(curves)}
    _share_counts(counts, stitches)
    panels, new_index, worst, converted = {}, {}, 0.0, 0
    for pname, curves in raw_curves.items():
        base = panel_base[pname]
        vertices = list(base["vertices"])
        edges = []
        for ei, (s_idx, e_idx, curve) in enumerate(curves):
            start, end = np.asarray(vertices[s_idx]), np.asarray(vertices[e_idx])
            count = counts[(pname, ei)]
            if curve[0] in ("cubic", "circle") or count > 1:
                segs, dev = _segments_for(curve, start, end, count)
                worst = max(worst, dev)
                converted += 1
            else:
                segs = [(start, curve[1] if curve[0] == "quadratic" else None, end)]
            first = len(edges)
            prev = s_idx
            for j, (_, rel, p1) in enumerate(segs):
                if j == len(segs) - 1:
                    nxt = e_idx
                else:
                    vertices.append((float(p1[0]), float(p1[1])))
                    nxt = len(vertices) - 1
                edges.append(Edge(prev, nxt, None if rel is None else (float(rel[0]), float(rel[1]))))
                prev = nxt
            new_index[(pname, ei)] = list(range(first, len(edges)))
        panels[pname] = Panel(name=pname, vertices=tuple(vertices), edges=tuple(edges),
                              translation=base["translation"], rotation=base["rotation"], label=base["label"])

    out_stitches = []
    for s in stitches:
        ia, ib = new_index[(s.a.panel, s.a.edge)], new_index[(s.b.panel, s.b.edge)]
        if len(ia) == 1:
            out_stitches.append(Stitch(EdgeRef(s.a.panel, ia[0]), EdgeRef(s.b.panel, ib[0]), s.right_wrong))
            continue
        reverse = _opposite_direction(panels[s.a.panel], s.a.edge, ia, panels[s.b.panel], ib)
        for j, ea in enumerate(ia):
            eb = ib[len(ib) - 1 - j] if reverse else ib[j]
            out_stitches.append(Stitch(EdgeRef(s.a.panel, ea), EdgeRef(s.b.panel, eb), s.right_wrong))
    return panels, out_stitches, {"converted_edges": converted, "max_deviation_cm": float(worst),
                                  "tolerance_cm": float(tolerance)}


def _share_counts(counts: dict, stitches) -> None:
    """A split edge splits its stitch partners the same way: every edge of a group joined by stitches
    takes the group's largest count (in place). Union-find, linear in the stitches."""
    parent: dict = {}

    def root(key):
        path = []
        while key in parent:
            path.append(key)
            key = parent[key]
        for k in path:
            parent[k] = key
        return key

    members = set()
    for s in stitches:
        a, b = (s.a.panel, s.a.edge), (s.b.panel, s.b.edge)
        members |= {a, b}
        ra, rb = root(a), root(b)
        if ra != rb:
            parent[ra] = rb
    largest: dict = {}
    for key in members:
        largest[root(key)] = max(largest.get(root(key), 0), counts[key])
    for key in members:
        counts[key] = largest[root(key)]


def _opposite_direction(panel_a, _edge, ia, panel_b, ib) -> bool:
    """Whether two stitched (split) edges run in opposite directions in the 3D placement."""
    va = geo.panel_vertices_3d(panel_a)
    vb = geo.panel_vertices_3d(panel_b)
    a0, a1 = va[panel_a.edges[ia[0]].start], va[panel_a.edges[ia[-1]].end]
    b0, b1 = vb[panel_b.edges[ib[0]].start], vb[panel_b.edges[ib[-1]].end]
    same = np.linalg.norm(a0 - b0) + np.linalg.norm(a1 - b1)
    opposite = np.linalg.norm(a0 - b1) + np.linalg.norm(a1 - b0)
    return bool(opposite <= same)


# --- writing ------------------------------------------------------------------------------------

def pattern_to_spec(pattern: Pattern) -> dict:
    """The canonical 2021-compatible spec dict (cm, relative quadratic curvature)."""
    panels = {}
    for name, p in pattern.panels.items():
        edges = []
        for e in p.edges:
            item = {"endpoints": [e.start, e.end]}
            if e.curvature is not None:
                item["curvature"] = [e.curvature[0], e.curvature[1]]
            edges.append(item)
        panel = {"vertices": [[x, y] for x, y in p.vertices], "edges": edges,
                 "translation": list(p.translation), "rotation": list(p.rotation)}
        if p.label is not None:
            panel["label"] = p.label
        panels[name] = panel
    stitches = []
    for s in pattern.stitches:
        item = [{"panel": s.a.panel, "edge": s.a.edge}, {"panel": s.b.panel, "edge": s.b.edge}]
        if s.right_wrong:
            item.append("right_wrong")
        stitches.append(item)
    body = {"panels": panels, "stitches": stitches}
    if pattern.panel_order:  # an empty order is no order
        body["panel_order"] = list(pattern.panel_order)
    props = {"curvature_coords": "relative", "normalize_panel_translation": False, "units_in_meter": 100,
             "normalized_edge_loops": True, **pattern.properties}
    spec = {"pattern": body, "properties": props}
    if pattern.parameters:
        spec.update(pattern.parameters)
    return spec


def dumps_pattern(pattern: Pattern) -> str:
    """Canonical JSON text: keys in insertion order, 2-space indent, shortest round-trip floats.

    Written with orjson (the standard library's encoder runs in pure Python whenever it indents,
    which made serialising the slowest step of ingestion); NaN/inf cannot occur in a parsed pattern."""
    return orjson.dumps(pattern_to_spec(pattern), option=orjson.OPT_INDENT_2).decode()


def save_pattern(pattern: Pattern, path: str | os.PathLike) -> Path:
    """Write the canonical spec atomically (temp file + rename)."""
    from dresscode.data.atomic import atomic_write_text

    return atomic_write_text(Path(path), dumps_pattern(pattern))

"""A sampler for the 2021 parametric sewing-pattern template format.

A 2021 template (``../shared/data/templates-2021/template_spec_with_comments.jsonc``) is a sewing
pattern in its template state plus ``parameters`` that edit it: ``length`` (multiplicative),
``additive_length`` (cm, after unit conversion) and ``curve`` (scales relative control points), each
influencing edges and meta-edges of named panels; ``parameter_order`` says in which order they apply;
``length_equality`` constraints, applied afterwards in ``constraint_order``, bring listed (meta-)edges
to their mean length. The edit semantics live in :mod:`dresscode.garments.template_ops`.

    template = Template.from_file("skirts/skirt_2_panels.json")
    sample = template.sample(np.random.default_rng(0))        # sample.pattern, sample.parameters
    pattern = template.instantiate({"length": 1.2})           # others stay at their template value

Values are relative to the template's own values (1 for ``length`` and ``curve``, 0 cm for
``additive_length`` in the real templates): a parameter at its template value changes nothing, so
``instantiate({})`` is the template itself (with its constraints enforced; one real template,
``skirt_4_panels``, does not hold its own constraints and moves by up to 0.4 cm).

Samples are plain patterns: ``Pattern.parameters`` is None (a sample is no longer a template), its
``properties`` carry ``{"template": <name>}``, and the drawn values travel in ``Sample.parameters``
(``additive_length`` in cm). ``sample`` never filters; ``sample_valid`` redraws invalid samples and
says how many draws it took. Draws are plain uniform per component (the 2021 generator nudged draws
within 0.01 of zero away from it, to keep its in-place edits invertible; nothing here is inverted).

Some templates' ranges reach invalid shapes by design (an armhole deeper than a shortened side
seam, a gather beyond the validator's stitch ratio): the 2021 generator redrew self-intersecting
samples, so the dataset it made is what ``sample_valid`` gives, not what ``sample`` gives.
"""

from __future__ import annotations

import copy
import os
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Callable, Mapping

import numpy as np

from dresscode.errors import PatternError
from dresscode.garments import template_ops as ops
from dresscode.garments.template_ops import (Constraint, CurveInfluence, Direction, EdgeInfluence, Parameter,
                                             ParameterKind, Value, fail, number, ordered_names, pair,
                                             parse_constraint, parse_parameter)
from dresscode.pattern.core import Edge, Panel, Pattern
from dresscode.pattern.spec import pattern_from_spec

__all__ = ["Constraint", "CurveInfluence", "Direction", "EdgeInfluence", "Parameter", "ParameterKind", "Sample",
           "Template", "Value", "load_templates_2021"]


@dataclass(frozen=True)
class Sample:
    """One draw of a template."""

    pattern: Pattern  # the sampled pattern (cm); parameters None, properties["template"] = name
    parameters: dict[str, Value]  # every parameter's value, in parameter_order (additive: cm)
    tries: int = 1  # draws it took (self-intersection redraws in ``sample``, all redraws in ``sample_valid``)


# --- the compiled edit program ------------------------------------------------------------------

@dataclass(frozen=True)
class _Step:
    """One (meta-)edge edit with its vertex rows in the template's concatenated vertex list."""

    rows: tuple[int, ...]  # (k + 1,) rows of the chain, start first
    direction: Direction
    along: tuple[float, float] | None
    influence: EdgeInfluence  # for messages


@dataclass(frozen=True)
class _Program:
    """The template's vertices, all panels concatenated, and every edit as row lists (the hot path)."""

    vertices: tuple[tuple[float, float], ...]  # (n_vertices_total,) points, cm
    vertex_start: dict[str, int]  # panel -> row of its first vertex
    steps: dict[str, tuple[_Step, ...]]  # parameter or constraint name -> its edits (not curves)


def _compile(pattern: Pattern, parameters: dict[str, Parameter], constraints: dict[str, Constraint]) -> _Program:
    vertex_start, vertices = {}, []
    for name, panel in pattern.panels.items():
        vertex_start[name] = len(vertices)
        vertices.extend(panel.vertices)

    def steps(influence):
        return tuple(_Step(tuple(vertex_start[i.panel] + v for v in i.chain), i.direction, i.along, i)
                     for i in influence if isinstance(i, EdgeInfluence))

    return _Program(tuple(vertices), vertex_start,
                    {**{n: steps(p.influence) for n, p in parameters.items()},
                     **{n: steps(c.influence) for n, c in constraints.items()}})


# --- the template -------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class Template:
    """A 2021 parametric template: the template-state pattern, its parameters and constraints."""

    name: str
    pattern: Pattern = field(repr=False)  # the template state, cm (``parameters`` keeps the raw sections)
    parameters: dict[str, Parameter] = field(repr=False)  # in parameter_order
    constraints: dict[str, Constraint] = field(repr=False)  # in constraint_order
    spec: dict = field(repr=False)  # a copy of the raw template spec
    source: str | None = None  # the file, for messages

    # -- construction --

    @classmethod
    def from_file(cls, path: str | os.PathLike) -> "Template":
        from dresscode.pattern.spec import parse_spec_json

        path = Path(path)
        try:
            data = path.read_bytes()
        except OSError as exc:
            raise PatternError(f"cannot read: {exc.strerror or exc}", kind="unreadable", source=str(path)) from None
        # not UTF-8, not JSON, too deep, a key twice in one object: one PatternError naming the file
        return cls.from_spec(parse_spec_json(data, source=str(path)), name=path.stem, source=str(path))

    @classmethod
    def from_spec(cls, spec: dict, *, name: str | None = None, source: str | None = None) -> "Template":
        """Read a template spec dict (copied: later changes to ``spec`` do not reach the template)."""
        spec = copy.deepcopy(spec)
        pattern = pattern_from_spec(spec, source=source, name=name or "template")
        raw_params = spec.get("parameters")
        if not isinstance(raw_params, dict):
            fail("a template needs a 'parameters' object", "not_a_template", source)
        for pname, praw in spec["pattern"]["panels"].items():
            if len(praw["edges"]) != pattern.panels[pname].edge_count:  # cubic/circle edges were split
                fail("template edges must be straight or quadratic (influences name edge ids)",
                     "unsupported_curve", source, pname)
        units = spec.get("properties", {}).get("units_in_meter", 100)
        unit_scale = 100.0 / float(units)
        params = {n: parse_parameter(n, raw_params[n], pattern, unit_scale, source)
                  for n in ordered_names(raw_params, spec.get("parameter_order"), "parameter", source)}
        raw_cons = spec.get("constraints", {})
        if not isinstance(raw_cons, dict):
            fail("'constraints' must be an object", "wrong_type", source)
        constraints = {n: parse_constraint(n, raw_cons[n], pattern, source)
                       for n in ordered_names(raw_cons, spec.get("constraint_order"), "constraint", source)}
        template = cls(name=pattern.name, pattern=pattern, parameters=params, constraints=constraints,
                       spec=spec, source=source)
        template._program  # noqa: B018 -- compile now: a bad template fails at load, not at a sample
        return template

    @property
    def notes(self) -> list[str]:
        """Irregularities of the template that sampling tolerates (gapped meta-edges)."""
        out = []
        for what, items in (("parameter", self.parameters), ("constraint", self.constraints)):
            for name, item in items.items():
                for inf in item.influence:
                    if isinstance(inf, EdgeInfluence) and inf.skipped:
                        out.append(f"{what} '{name}': panel '{inf.panel}' meta-edge {list(inf.edges)} skips "
                                   f"vertex {', '.join(map(str, inf.skipped))} (it does not move)")
        return out

    @cached_property
    def _program(self) -> _Program:
        return _compile(self.pattern, self.parameters, self.constraints)

    # -- values --

    def template_values(self) -> dict[str, Value]:
        """Every parameter's template value (the values ``instantiate({})`` uses)."""
        return {n: p.value for n, p in self.parameters.items()}

    def draw(self, rng: np.random.Generator) -> dict[str, Value]:
        """Uniform values for every parameter (per component), in parameter_order."""
        lows, highs = self._bounds
        u = rng.uniform(lows, highs).tolist()  # one call: (n_components,)
        out, k = {}, 0
        for name, p in self.parameters.items():
            if p.component_count == 1:
                out[name] = u[k]
            else:
                out[name] = (u[k], u[k + 1])
            k += p.component_count
        return out

    @cached_property
    def _bounds(self) -> tuple[np.ndarray, np.ndarray]:
        ranges = [r for p in self.parameters.values() for r in p.ranges]
        return np.array([r[0] for r in ranges]), np.array([r[1] for r in ranges])

    def _checked(self, values: Mapping[str, object]) -> dict[str, Value]:
        out = self.template_values()
        for name, v in values.items():
            p = self.parameters.get(name)
            if p is None:
                fail(f"unknown parameter '{name}' (has {', '.join(self.parameters)})", "unknown_parameter", self.source)
            where = f"parameter '{name}'"
            if p.component_count == 2:
                out[name] = pair(list(v) if isinstance(v, (tuple, np.ndarray)) else v, where, self.source)
            else:
                out[name] = number(float(v) if isinstance(v, np.floating) else v, where, self.source)
        return out

    # -- sampling --

    def sample(self, rng: np.random.Generator, *, redraw_self_intersecting: bool = True,
               max_draws: int = 100) -> Sample:
        """Every parameter uniform in its range, as the 2021 generator samples.

        The generator that produced the 2021 dataset (and so SewingGPT's training data) redrew a
        sample whose panel outline crossed itself, up to 100 times; ``redraw_self_intersecting``
        does the same and counts the draws in ``Sample.tries``. Nothing else is filtered here (see
        ``sample_valid``); ``redraw_self_intersecting=False`` gives the raw first draw."""
        from dresscode.pattern.validate import self_intersecting

        for tries in range(1, max_draws + 1):
            values = self.draw(rng)
            pattern = self._apply(values)
            if not redraw_self_intersecting or not self_intersecting(pattern):
                break
        return Sample(pattern=pattern, parameters=values, tries=tries)

    def instantiate(self, values: Mapping[str, object]) -> Pattern:
        """The pattern at ``values`` (name -> value; missing ones stay at the template value).

        Values outside a parameter's range are allowed (the range is the sampling range)."""
        return self._apply(self._checked(values))

    def sample_valid(self, rng: np.random.Generator, *, max_tries: int = 10,
                     validate: Callable[[Pattern], None] | None = None) -> Sample:
        """Draw until ``validate`` (default: ``validate_pattern`` with its defaults) accepts.

        Returns the accepted sample with ``tries`` set; when all ``max_tries`` draws fail, raises a
        :class:`PatternError` of kind ``no_valid_sample`` naming the template file and, from the last
        failure, its kind, panel and edge."""
        if max_tries < 1:
            raise ValueError(f"max_tries must be at least 1, got {max_tries}")
        if validate is None:
            from dresscode.pattern.validate import validate_pattern as validate
        last = None
        for tries in range(1, max_tries + 1):
            sample = self.sample(rng)
            try:
                validate(sample.pattern)
            except PatternError as err:
                last = err
                continue
            return Sample(pattern=sample.pattern, parameters=sample.parameters, tries=tries)
        raise PatternError(f"no valid sample in {max_tries} tries; last: {last.kind}: {last.detail}",
                           kind="no_valid_sample", source=self.source or self.name, panel=last.panel, edge=last.edge)

    # -- the edit program --

    def _apply(self, values: dict[str, Value]) -> Pattern:
        prog = self._program
        vertices = list(prog.vertices)  # working copy: (n_vertices_total,) points
        controls: dict[tuple[str, int], tuple[float, float]] = {}  # (panel, edge) -> edited control
        for name, p in self.parameters.items():
            value = values[name]
            if value == p.value:  # at the template value: nothing changes (bit for bit)
                continue
            if p.kind is ParameterKind.CURVE:
                factor = value / p.value if p.component_count == 1 else (value[0] / p.value[0], value[1] / p.value[1])
                for inf in p.influence:
                    key = (inf.panel, inf.edge)
                    control = controls.get(key) or self.pattern.panels[inf.panel].edges[inf.edge].curvature
                    controls[key] = ops.scale_control(control, factor)
                continue
            multiplicative = p.kind is ParameterKind.LENGTH
            amount = value / p.value if multiplicative else value - p.value
            edit = ops.scale_chain if multiplicative else ops.extend_chain
            for step in prog.steps[name]:
                try:
                    moved = edit([vertices[r] for r in step.rows], amount, step.direction, along=step.along)
                except ops.DegenerateChain as exc:
                    inf = step.influence
                    fail(f"parameter '{name}' = {value:.6g}: edges {list(inf.edges)}: {exc}", "degenerate_edge",
                         self.source, inf.panel, inf.edges[0])
                for r, point in zip(step.rows, moved):
                    vertices[r] = point
        for name in self.constraints:
            self._enforce(name, vertices)
        return self._build(vertices, controls)

    def _enforce(self, name: str, vertices: list) -> None:
        """Bring the constraint's chains to their mean length (in place on the working copy)."""
        steps = self._program.steps[name]
        if not steps:
            return
        try:
            lengths = [ops.chain_length([vertices[r] for r in s.rows], s.along) for s in steps]
            for step, length in zip(steps, lengths):
                if length < ops.AXIS_TOLERANCE_CM:
                    raise ops.DegenerateChain(f"panel '{step.influence.panel}' edges {list(step.influence.edges)} "
                                              f"have zero length")
            for step, factor in zip(steps, ops.equalizing_factors(lengths)):
                if factor != 1.0:
                    moved = ops.scale_chain([vertices[r] for r in step.rows], factor, step.direction, along=step.along)
                    for r, point in zip(step.rows, moved):
                        vertices[r] = point
        except ops.DegenerateChain as exc:
            fail(f"constraint '{name}': {exc}", "degenerate_edge", self.source)

    def _build(self, vertices: list, controls: dict) -> Pattern:
        start = self._program.vertex_start
        panels = {}
        for name, base in self.pattern.panels.items():
            edges = base.edges
            if controls:
                edited = {ei: c for (pn, ei), c in controls.items() if pn == name}
                if edited:
                    edges = tuple(Edge(e.start, e.end, edited[i]) if i in edited else e for i, e in enumerate(edges))
            first = start[name]
            panels[name] = Panel(name=name, vertices=tuple(vertices[first:first + len(base.vertices)]), edges=edges,
                                 translation=base.translation, rotation=base.rotation, label=base.label)
        return Pattern(name=self.name, panels=panels, stitches=self.pattern.stitches,
                       panel_order=self.pattern.panel_order, source=f"{self.source or self.name} (sample)",
                       properties={**self.pattern.properties, "template": self.name}, parameters=None)


# --- registry -----------------------------------------------------------------------------------

def load_templates_2021(folder: str | os.PathLike) -> dict[str, Template]:
    """Every ``*.json`` under ``folder`` (recursively) as a template, keyed by file stem, sorted.

    Strict: a JSON file that is not a valid template, or two files with the same stem, raise
    :class:`PatternError` naming the file (call :meth:`Template.from_file` per file to quarantine)."""
    folder = Path(folder)
    if not folder.is_dir():
        raise PatternError("not a folder", kind="unreadable", source=str(folder))
    out: dict[str, Template] = {}
    for path in sorted(folder.rglob("*.json")):
        if path.stem in out:
            raise PatternError(f"template name '{path.stem}' also used by {out[path.stem].source}",
                               kind="duplicate_template", source=str(path))
        out[path.stem] = Template.from_file(path)
    if not out:
        raise PatternError("no template files (*.json)", kind="empty_folder", source=str(folder))
    return dict(sorted(out.items()))

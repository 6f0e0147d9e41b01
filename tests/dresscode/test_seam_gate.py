"""The seam gate's gather allowance: a gathered seam closes to a larger gap than a plain one.

The weld bound of each seam pair is loosened by the sagitta of the excess cloth its gather must buckle
out of the seam line (``quality.gather_allowance``): checked against the exact circular arc, on a
synthetic two-panel seam with set gaps, and on a real drape of the library's dress with a gathered
skirt under a waistband (coarse mesh, CPU, about a minute).
"""

from __future__ import annotations

import numpy as np
import pytest

from dresscode.drape.config import DrapeConfig
from dresscode.drape.mesh import HEAVY_GATHER_RATIO, mesh_pattern
from dresscode.drape.quality import DrapeStats, gather_allowance, seams_open
from dresscode.drape.run import measure_seams


def _exact_sagitta(ratio: float, spacing: float) -> float:
    """Sagitta of a circular arc of length ratio * spacing on the chord spacing (bisection on the half-angle)."""
    lo, hi = 1e-9, np.pi / 2
    for _ in range(200):  # t / sin t grows from 1 (t -> 0) to pi / 2 (a semicircle)
        t = 0.5 * (lo + hi)
        lo, hi = (t, hi) if t / np.sin(t) < ratio else (lo, t)
    radius = spacing / (2 * np.sin(t))
    return float(radius * (1 - np.cos(t)))


def test_gather_allowance_is_the_sagitta_of_the_excess():
    assert gather_allowance(np.array([1.0]), np.array([20.0]))[0] == 0.0  # a plain seam leaves no gap
    ratios = np.linspace(1.0, HEAVY_GATHER_RATIO, 26)
    allowance = gather_allowance(ratios, np.full(26, 20.0))
    assert (np.diff(allowance) > 0).all()  # monotone in the gather
    # worked example: r = 1.2 on s = 20 mm carries e = 4 mm of excess; h = sqrt(3 * 20 * 4 / 8) = sqrt(30) mm
    assert gather_allowance(np.array([1.2]), np.array([20.0]))[0] == pytest.approx(np.sqrt(30.0), rel=1e-12)
    # the small-excess form stays within 4 % under the exact arc up to the heavy-gather ratio
    for r in (1.01, 1.1, 1.2, HEAVY_GATHER_RATIO):
        exact = _exact_sagitta(r, 20.0)
        assert 0.96 * exact < gather_allowance(np.array([r]), np.array([20.0]))[0] <= exact, r


def _two_panel_seam(lower_width: float, edge_cm: float):
    """A 40 x 20 cm panel whose bottom edge is sewn to the top edge of a ``lower_width`` x 20 cm panel below it."""
    from dresscode.pattern.core import Edge, EdgeRef, Panel, Pattern, Stitch

    def rect(name: str, width: float, y: float) -> Panel:
        corners = ((0.0, 0.0), (width, 0.0), (width, 20.0), (0.0, 20.0))
        return Panel(name, corners, tuple(Edge(i, (i + 1) % 4) for i in range(4)),
                     translation=(-width / 2, y, 20.0))

    pattern = Pattern("seam", {"upper": rect("upper", 40.0, 100.0), "lower": rect("lower", lower_width, 80.0)},
                      stitches=(Stitch(EdgeRef("upper", 0), EdgeRef("lower", 2)),))
    return mesh_pattern(pattern, edge_cm=edge_cm)


def _gate_with_one_open_pair(garment, gap_mm: float) -> DrapeStats:
    """Every pair closed but the middle one, left ``gap_mm`` apart (across the seam line, along z)."""
    x = garment.vertices.copy()
    a, b = garment.seam_pairs[:, 0], garment.seam_pairs[:, 1]
    x[b] = x[a]
    middle = len(garment.seam_pairs) // 2
    x[b[middle], 2] += gap_mm * 1e-3
    assert not garment.seam_junction[middle]
    return measure_seams(garment, x, DrapeStats())


def test_a_gathered_seam_passes_at_a_gap_that_fails_a_plain_one():
    config = DrapeConfig()
    plain = _two_panel_seam(40.0, edge_cm=2.0)  # 20 segments on both edges: s = 20 mm
    gathered = _two_panel_seam(48.0, edge_cm=2.4)  # r = 1.2: 20 segments, 2.4 cm on the longer edge, s = 20 mm
    assert np.allclose(plain.seam_ratio, 1.0) and np.allclose(plain.seam_spacing_cm, 2.0)
    assert np.allclose(gathered.seam_ratio, 1.2) and np.allclose(gathered.seam_spacing_cm, 2.0)
    assert not gathered.seam_gathered.any()  # a mild gather: judged with the plain bounds plus its allowance

    s = _gate_with_one_open_pair(plain, 12.0)
    assert s.seam_gap_mm == pytest.approx(12.0) and s.gather_allowance_mm == 0.0 and s.seam_excess_mm == s.seam_gap_mm
    assert seams_open(s, config)

    s = _gate_with_one_open_pair(gathered, 12.0)
    assert s.seam_gap_mm == pytest.approx(12.0) and s.gather_allowance_mm == pytest.approx(np.sqrt(30.0))
    assert s.seam_excess_mm == pytest.approx(12.0 - np.sqrt(30.0)) and s.seam_excess_p95_mm < config.max_seam_gap_p95_mm
    assert not seams_open(s, config)


def test_heavy_gathers_keep_the_junction_bound():
    heavy = _two_panel_seam(60.0, edge_cm=2.0)  # r = 1.5
    assert heavy.seam_gathered.all() and heavy.seam_junction.all() and (heavy.seam_allowance_mm == 0).all()


@pytest.fixture(scope="module")
def waistband_dress():
    """The library's dress with a waistband, drawn where its skirt gathers into the band by 1 < r < 1.25."""
    from dresscode.garments.library import templates_for
    from dresscode.garments.template import Template

    template = Template.from_spec(templates_for()["waistband_dress"], name="waistband_dress")
    return template.sample(np.random.default_rng(1)).pattern


def test_gathered_waistband_dress_drapes_through_the_seam_gate(waistband_dress):
    from dresscode.drape.run import drape_pattern

    config = DrapeConfig(edge_cm=4.0, drape_seconds=1.2, settle_min_seconds=0.4, sew_hold_seconds=0.3)
    r = drape_pattern(waistband_dress, None, config=config, device="cpu", retry=False)
    g, s = r.garment, r.stats
    waist = np.isin(g.seam_stitch, [i for i, st in enumerate(waistband_dress.stitches)
                                    if {st.a.panel, st.b.panel} & {"skirt_front", "skirt_back"}
                                    and {st.a.panel, st.b.panel} & {"waistband_front", "waistband_back"}])
    ratio = float(g.seam_ratio[waist].max())
    assert 1.0 < ratio < HEAVY_GATHER_RATIO and (g.seam_allowance_mm[waist] > 0).all()
    assert (g.seam_allowance_mm[~waist] == 0).all()  # every other seam is plain
    assert s.ok, s.message
    assert s.seam_excess_mm <= s.seam_gap_mm and s.seam_excess_p95_mm <= config.max_seam_gap_p95_mm


def test_an_open_seam_beside_stretched_cloth_is_called_too_small():
    from dresscode.drape.quality import DrapeStats, FailureReason, describe

    config = DrapeConfig()
    stats = DrapeStats(seam_excess_mm=13.0, seam_excess_p95_mm=12.0, junction_excess_mm=9.0, gather_allowance_mm=0.0,
                       seam_gap_mm=13.0, seam_gap_p95_mm=12.0, junction_gap_mm=9.0, sew_p99_stretch=0.45)
    assert "too small for the body" in describe(stats, config, FailureReason.SEAM_OPEN)
    stats.sew_p99_stretch = 0.05  # the cloth is slack: the seam is caught, not pulled apart
    assert "too small" not in describe(stats, config, FailureReason.SEAM_OPEN)

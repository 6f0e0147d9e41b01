"""Fitting a drawn waistband to the body: a band too short for the waist is let out, the rest kept."""

from __future__ import annotations

import numpy as np
import pytest

from dresscode.body import default_body
from dresscode.drape.config import DrapeConfig
from dresscode.garment.fit import EASE_CM, body_girth, fit_waistband
from dresscode.garments import attribute_rules as rules
from dresscode.pattern.spec import pattern_from_spec
from dresscode.pattern.validate import find_problems


def _rect(w: float, h: float, translation, back: bool) -> dict:
    """A w x h cm rectangle, origin at its top centre; edges: 0 bottom, 1 right side, 2 top, 3 left side."""
    v = [[-w / 2, -h], [w / 2, -h], [w / 2, 0.0], [-w / 2, 0.0]]
    return {"vertices": v, "edges": [{"endpoints": [i, (i + 1) % 4]} for i in range(4)],
            "translation": list(translation), "rotation": [0.0, 180.0, 0.0] if back else [0.0, 0.0, 0.0]}


def band_skirt(half_band_cm: float, *, band: bool = True) -> "Pattern":  # noqa: F821
    """A 2021-style skirt: a front and a back band (4 cm tall) over two gathered 62 cm skirt panels,
    placed around the default body's waist."""
    body = default_body()
    top = body.landmark_y("waist") * 100 + 2.0
    panels = {"front": _rect(62.0, 55.0, (0.0, top - 4.0, 16.0), False),
              "back": _rect(62.0, 55.0, (0.0, top - 4.0, -16.0), True)}
    stitches = [[{"panel": "front", "edge": 1}, {"panel": "back", "edge": 3}],
                [{"panel": "front", "edge": 3}, {"panel": "back", "edge": 1}]]
    if band:
        panels["wb_front"] = _rect(half_band_cm, 4.0, (0.0, top, 16.0), False)
        panels["wb_back"] = _rect(half_band_cm, 4.0, (0.0, top, -16.0), True)
        stitches += [[{"panel": "wb_front", "edge": 1}, {"panel": "wb_back", "edge": 3}],
                     [{"panel": "wb_front", "edge": 3}, {"panel": "wb_back", "edge": 1}],
                     [{"panel": "wb_front", "edge": 0}, {"panel": "front", "edge": 2}],
                     [{"panel": "wb_back", "edge": 0}, {"panel": "back", "edge": 2}]]
    spec = {"pattern": {"panels": panels, "stitches": stitches},
            "properties": {"curvature_coords": "relative", "units_in_meter": 100}}
    return pattern_from_spec(spec, name="band_skirt")


def _edge_length(pattern, panel: str, edge: int) -> float:
    p = pattern.panels[panel]
    e = p.edges[edge]
    return float(np.linalg.norm(np.subtract(p.vertices[e.end], p.vertices[e.start])))


def test_the_torso_girth_is_read_from_the_body_mesh():
    body = default_body()
    waist = body_girth(body, body.landmark_y("waist") * 100)
    assert abs(waist - body.measurements.waist) <= 0.03 * body.measurements.waist
    assert body_girth(body, body.landmark_y("hip") * 100) > waist  # hips are wider than the waist
    assert body_girth(body, body.landmark_y("head_top") * 100 + 5.0) == 0.0  # above the head: no body


def test_a_band_shorter_than_the_waist_is_let_out_to_the_girth_and_ease():
    body, drawn = default_body(), band_skirt(30.0)
    fitted, fit = fit_waistband(drawn, body, thickness_m=0.005)
    assert fit is not None and set(fit.panels) == {"wb_front", "wb_back"}
    assert fit.band_cm == pytest.approx(60.0, abs=0.1) and fit.girth_cm > 75.0
    assert fit.target_cm == pytest.approx(fit.girth_cm + 2 * np.pi * 0.5 + EASE_CM)
    placed = rules.place_panels(fitted)
    mid = 0.5 * (placed["wb_front"].lo[1] + placed["wb_front"].hi[1])
    assert rules.girth(placed, ["wb_front", "wb_back"], mid) == pytest.approx(fit.target_cm, rel=1e-6)
    for panel in ("wb_front", "wb_back"):  # the side seams keep their length; the band is only longer
        assert _edge_length(fitted, panel, 1) == pytest.approx(_edge_length(drawn, panel, 1))
        assert _edge_length(fitted, panel, 0) == pytest.approx(30.0 * fit.scale)
    assert fitted.panels["front"] == drawn.panels["front"] and fitted.panels["back"] == drawn.panels["back"]
    assert fitted.stitches == drawn.stitches and not find_problems(fitted)


def test_a_band_that_goes_round_the_body_and_a_skirt_without_one_are_left_alone():
    body = default_body()
    loose = band_skirt(46.0)
    same, fit = fit_waistband(loose, body)
    assert same is loose and fit is not None and fit.scale == 1.0 and fit.band_cm > fit.girth_cm
    plain = band_skirt(30.0, band=False)
    same, fit = fit_waistband(plain, body)
    assert same is plain and fit is None


@pytest.mark.slow
def test_the_short_band_fails_stretched_and_drapes_once_let_out():
    from dresscode.drape.run import drape_pattern

    config = DrapeConfig(edge_cm=4.0, drape_seconds=1.2, settle_min_seconds=0.4, sew_hold_seconds=0.3)
    body, drawn = default_body(), band_skirt(30.0)
    short = drape_pattern(drawn, body, config=config, device="cpu", retry=False).stats
    # too small: the seams stay open against the stretched band (at 2 cm edges) or close into a band
    # stretched past the bound (at these coarse 4 cm ones)
    assert not short.ok and short.reason in ("seam_open", "stretch") and short.p99_stretch > config.max_p99_stretch
    fitted, _ = fit_waistband(drawn, body, thickness_m=config.thickness + config.body_margin)
    let_out = drape_pattern(fitted, body, config=config, device="cpu", retry=False).stats
    assert let_out.ok, let_out.message
    assert let_out.p99_stretch < short.p99_stretch


def _library(name: str, seed: int = 0):
    from dresscode.garments.library import templates_for
    from dresscode.garments.template import Template

    return Template.from_spec(templates_for()[name], name=name).sample(np.random.default_rng(seed)).pattern


def _narrowed(pattern, factor: float):
    from dresscode.garment.fit import _widened

    return pattern.with_(panels={n: _widened(p, factor) for n, p in pattern.panels.items()})


def test_trousers_narrower_than_the_hips_are_graded_to_them():
    from dresscode.garment.fit import fit_hips

    body = default_body()
    marks = rules.Landmarks.of(body.measurements)
    drawn = _library("pants")
    same, fit = fit_hips(drawn, body)  # the library's trousers pass the hips: left alone
    assert same is drawn and fit is not None and fit.scale == 1.0 and fit.band_cm >= fit.girth_cm
    narrow = _narrowed(drawn, 0.8)
    fitted, fit = fit_hips(narrow, body, thickness_m=0.005)
    assert fit is not None and fit.band_cm < fit.girth_cm and fit.scale > 1.0
    assert fit.target_cm == pytest.approx(fit.girth_cm + 2 * np.pi * 0.5 + EASE_CM)
    placed = rules.place_panels(fitted)
    roles = rules.panel_roles(placed, rules.stitch_neighbours(fitted), marks)
    assert set(fit.panels) == {n for n, r in roles.items() if r is rules.Role.LOWER}
    assert rules.girth(placed, list(fitted.panels), marks.hip_y) == pytest.approx(fit.target_cm, rel=1e-4)
    assert fitted.stitches == narrow.stitches and not find_problems(fitted)


def test_a_top_and_a_dress_bodice_are_not_graded():
    from dresscode.garment.fit import fit_hips

    body = default_body()
    tee = _narrowed(_library("tshirt"), 0.7)  # no lower panel crosses the hips: a top is not widened there
    same, fit = fit_hips(tee, body)
    assert same is tee and (fit is None or fit.scale == 1.0)


def test_the_drape_fit_records_what_it_changed():
    from dresscode.garment.fit import fit_for_drape

    body = default_body()
    fitted, record = fit_for_drape(band_skirt(30.0), body, DrapeConfig())
    assert set(record) == {"waistband"} and record["waistband"]["scale"] > 1.0
    fitted, record = fit_for_drape(_narrowed(_library("pants"), 0.8), body, DrapeConfig())
    assert "hips" in record and record["hips"]["scale"] > 1.0
    drawn = _library("pants")
    assert fit_for_drape(drawn, body, DrapeConfig()) == (drawn, None)

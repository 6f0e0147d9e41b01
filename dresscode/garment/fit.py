"""Fit a drawn pattern to the body it is draped on, before the drape: let a short waistband out,
grade the hips of a garment too narrow to pass them.

SewingGPT learned the 2021 templates among its garments, and their waistband skirt has a 60 cm band
(the template's default) for a body of about 81 cm at the waist, the project's body's girth too: the
2021 data let the band stretch a third. Cotton does not. A skirt drawn in that style keeps the band:
the sewing cannot close its side seams (they stay about 13 mm apart while the cloth beside them is
stretched 37 % at the p99), and every draw of the prompt fails the same way. A tailor lets the band out; so
does ``fit_waistband``: a ring of waistband panels (``Role.WAISTBAND`` of the attribute reader) shorter
than the skin's girth where it sits (it cannot be worn without stretching) is widened along its
length to that girth plus the cloth's thickness around and an ease (each band panel's horizontal
axis, about its centre). Its side seams keep their lengths; the edge sewn to the skirt gets longer,
so the skirt is gathered less. A band that already fits is left as it is (a loose band is a style),
and so is every other panel.

Trousers and jumpsuits are drawn too narrow the same way (the shipped model's jumpsuits measure 69-88 cm
round the hips against the body's 103: every one failed its drape with seams 11-33 mm open and the cloth
stretched 20-52 %). ``fit_hips`` grades them: when the garment's girth at the body's hip line is less than
the skin's, the lower panels across that line (``Role.LOWER``: legs, skirt panels; not a bodice, whose
chest would grow too) are widened about their centres until the garment goes round the hips with the
same thickness and ease; and so they do where the seat, between the hips and the crotch, is wider than
the garment there (a narrow seat left the back seam of graded jumpsuits 10 mm open over cloth stretched
13 %). The edges they share with a bodice or band become a gathered seam.

    fitted, fit = fit_waistband(pattern, body)
    fit.as_dict()   # {"panels": [...], "band_cm": 60.0, "girth_cm": 84.1, "target_cm": 89.2, "scale": 1.49}
    fitted, record = fit_for_drape(pattern, body, DrapeConfig())   # what the garment chain drapes
    record          # {"waistband": {...}, "hips": {...}}: what was changed, each fit's numbers
"""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass, replace

import numpy as np

from dresscode.body.mesh import Body
from dresscode.garments import attribute_rules as rules
from dresscode.pattern.core import Pattern
from dresscode.pattern.geometry import rotation_matrix_xyz

log = logging.getLogger(__name__)

__all__ = ["BandFit", "body_girth", "fit_for_drape", "fit_hips", "fit_waistband"]

EASE_CM = 2.0        # girth a band keeps over the body (the library's waist ease)
HEIGHTS = 5          # heights across the band at which band and body girths are compared
GRADE_ROUNDS = 4     # corrections of the hip grade's scale (panels tilted in the world widen off their width)
SEAT_STEP_CM = 2.0   # the hip grade compares girths this far apart from the hip line down to the crotch


@dataclass(frozen=True)
class BandFit:
    """What ``fit_waistband`` found and did (lengths in cm; ``scale`` 1.0: left as it was)."""

    panels: tuple[str, ...]
    band_cm: float      # the band's girth as drawn (its shortest across its height)
    girth_cm: float     # the body's girth where the band sits (its largest across the band's height)
    target_cm: float    # what the band needs: girth + the cloth's thickness around + ease
    scale: float        # the band's panels were widened by this

    def as_dict(self) -> dict:
        out = asdict(self)
        out["panels"] = list(self.panels)
        return {k: round(v, 3) if isinstance(v, float) else v for k, v in out.items()}


def body_girth(body, y_cm: float) -> float:
    """The torso's girth (cm) at height ``y_cm`` of the body frame: the perimeter of the convex hull
    of the largest loop of the body's cross-section (cloth bridges the hollows; arms and hands that
    reach this height are other, smaller loops). 0 where the plane misses the body. ``body``: a
    ``Body`` or its ``trimesh.Trimesh`` (``Body.to_trimesh``, to cut one mesh at several heights)."""
    from scipy.spatial import ConvexHull

    mesh = body.to_trimesh() if isinstance(body, Body) else body
    section = mesh.section(plane_origin=[0.0, y_cm / 100.0, 0.0], plane_normal=[0.0, 1.0, 0.0])
    if section is None:
        return 0.0
    loops = [np.asarray(d)[:, [0, 2]] for d in section.discrete if len(d) >= 3]
    if not loops:
        return 0.0
    torso = max(loops, key=lambda p: abs(_area(p)))
    hull = torso[ConvexHull(torso).vertices]
    return float(np.linalg.norm(hull - np.roll(hull, 1, axis=0), axis=1).sum() * 100.0)


def _area(points: np.ndarray) -> float:
    x, z = points[:, 0], points[:, 1]
    return 0.5 * float(np.dot(x, np.roll(z, 1)) - np.dot(z, np.roll(x, 1)))


def fit_waistband(pattern: Pattern, body: Body, *, ease_cm: float = EASE_CM,
                  thickness_m: float = 0.005) -> tuple[Pattern, BandFit | None]:
    """``pattern`` with its waistband let out to fit ``body``, and what was done (None: no band).

    thickness_m: how far the cloth's mid-surface sits off the skin (the drape's particle radius and
    body margin): the band's girth there is 2 pi that much longer than the skin's."""
    placed, roles, marks = rules.layout(pattern, body.measurements)
    bands = [n for n, r in roles.items() if r is rules.Role.WAISTBAND]
    if not bands:
        return pattern, None
    lo = max(placed[n].lo[1] for n in bands)
    hi = min(placed[n].hi[1] for n in bands)
    heights = np.linspace(lo, hi, HEIGHTS + 2)[1:-1] if hi > lo else np.array([lo])
    band = min(rules.girth(placed, bands, h) for h in heights)
    mesh = body.to_trimesh()
    girth = max(body_girth(mesh, h) for h in heights)
    target = _target(girth, thickness_m, ease_cm)
    scale = target / band if band > 0 and girth > 0 and band < girth else 1.0
    fit = BandFit(panels=tuple(bands), band_cm=float(band), girth_cm=float(girth), target_cm=float(target),
                  scale=float(scale))
    if scale == 1.0:
        return pattern, fit
    return _widened_panels(pattern, bands, scale), fit


def fit_hips(pattern: Pattern, body: Body, *, ease_cm: float = EASE_CM,
             thickness_m: float = 0.005) -> tuple[Pattern, BandFit | None]:
    """``pattern`` with its lower panels widened to pass ``body``'s hips and seat, and what was done (None:
    the garment does not go round the hip line, or no lower panel crosses it).

    The girths are compared every ``SEAT_STEP_CM`` from the hip line down to just above the crotch (the
    seat, where trousers cut narrow under the hips pull their back seam open); the height that needs the
    most decides. In the fit, ``band_cm`` is the garment's girth there as drawn (every bodice and lower
    panel across it) and ``girth_cm`` the skin's; only the lower panels are widened (``scale``), so that
    the whole reaches ``target_cm``."""
    placed, roles, marks = rules.layout(pattern, body.measurements)
    main = [n for n, r in roles.items() if r in (rules.Role.BODICE, rules.Role.LOWER)]
    lower = [n for n in main if roles[n] is rules.Role.LOWER and placed[n].lo[1] < marks.hip_y < placed[n].hi[1]]
    if not lower or not rules.girth_at(placed, main, marks.hip_y):
        return pattern, None
    mesh, fit, part, h = body.to_trimesh(), None, 0.0, marks.hip_y
    for y in np.arange(marks.hip_y, marks.crotch_y + SEAT_STEP_CM / 2, -SEAT_STEP_CM):
        drawn, here = rules.girth_at(placed, main, y), rules.girth(placed, lower, y)
        girth = body_girth(mesh, y)
        if not drawn or here <= 0 or girth <= 0:
            continue
        target = _target(girth, thickness_m, ease_cm)
        scale = (target - (drawn - here)) / here if drawn < girth else 1.0
        if fit is None or scale > fit.scale:
            fit, part, h = BandFit(panels=tuple(lower), band_cm=float(drawn), girth_cm=float(girth),
                                   target_cm=float(target), scale=float(scale)), here, float(y)
    if fit is None or fit.scale == 1.0:
        return pattern, fit

    scale, rest = fit.scale, fit.band_cm - part  # rest: the bodice's share of the girth there
    for _ in range(GRADE_ROUNDS):  # a panel tilted in the world widens a little off its width at h: correct
        now = rules.girth(rules.place_panels(_widened_panels(pattern, lower, scale)), lower, h)
        correction = (fit.target_cm - rest) / now if now > 0 else 1.0
        if abs(correction - 1.0) < 1e-6:
            break
        scale *= correction
    return _widened_panels(pattern, lower, scale), replace(fit, scale=float(scale))


def fit_for_drape(pattern: Pattern, body: Body, drape) -> tuple[Pattern, dict | None]:
    """What the garment chain drapes: ``pattern`` with its waistband let out and its hips graded for
    ``drape`` (a DrapeConfig: the cloth sits its particle radius and the body margin off the skin), and
    the record of what changed ({"waistband": fit, "hips": fit}, each fit's ``as_dict``); (pattern, None)
    when nothing did. A fit whose pattern would fail validation is not used."""
    from dresscode.pattern.validate import find_problems

    thickness, record = drape.thickness + drape.body_margin, {}
    for key, fitter, what in (("waistband", fit_waistband, "the waistband let out"),
                              ("hips", fit_hips, "the hips graded")):
        fitted, fit = fitter(pattern, body, thickness_m=thickness)
        if fit is None or fit.scale == 1.0:
            continue
        if find_problems(fitted, first_only=True):
            log.info("%s: %s to %.1f cm fails validation: kept as drawn", pattern.name, what, fit.target_cm)
            continue
        pattern, record[key] = fitted, fit.as_dict()
    return pattern, record or None


def _target(girth_cm: float, thickness_m: float, ease_cm: float) -> float:
    """What a ring of cloth round a girth of skin needs: the cloth's mid-surface sits ``thickness_m`` off
    the skin (2 pi that much longer round), plus the ease."""
    return girth_cm + 2.0 * np.pi * thickness_m * 100.0 + ease_cm


def _widened_panels(pattern: Pattern, names, scale: float) -> Pattern:
    """``pattern`` with the named panels widened by ``scale`` (``_widened``)."""
    return pattern.with_(panels={**pattern.panels, **{n: _widened(pattern.panels[n], scale) for n in names}})


def _widened(panel, scale: float):
    """The panel stretched by ``scale`` along its local axis that lies most horizontal in the world,
    about the centre of its outline on that axis (edge curvature is relative: it follows)."""
    rotation = rotation_matrix_xyz(panel.rotation)  # columns: the local x, y, z axes in the world
    axis = 0 if abs(rotation[1, 0]) <= abs(rotation[1, 1]) else 1
    v = np.asarray(panel.vertices, float)
    centre = 0.5 * (v[:, axis].min() + v[:, axis].max())
    v[:, axis] = centre + (v[:, axis] - centre) * scale
    return panel.with_(vertices=tuple((float(x), float(y)) for x, y in v))

"""The hang and displacement gates: a hem that does not come down as far as its cloth hangs, a garment
that fell off what holds it up.

Seams, penetration and stretch can all pass on a garment a person sees is wrong: a flared skirt whose
side hems stick out like stiff wings, a jacket that rode up to the bust. Both have hem points far above
where gravity puts them. A hanging panel (the bodice and the lower part: skirts, legs, a dress's
skirt; not sleeves, hoods or bands) hangs from its top: a point ``d`` cm below the top of the flat
panel should end about ``d`` cm below the top of the draped panel, a little less where the cloth
flares out or folds, far less where it sticks out or rides up. For the points of the lowest quarter of
each hanging panel (its hem region) the gate takes

    r = (draped panel top - draped height of the point) / (flat panel top - flat height of the point)

and reads the 10th percentile over the garment: 1 for cloth hanging straight, cos(flare) for a cone
(0.87 at 30 degrees), near 0 for a hem sticking out sideways. A panel counts as hanging when its
local y axis is within 25 degrees of the world's up (a panel laid across, such as a T-pose sleeve, is
not).

The displacement gate reads where the garment's top ended: a garment with a bodice hangs from the
shoulders, so the top of its bodice panels must stay above the bust line; a skirt or trousers (lower
panels only) is held at the waist or the hips, so its top must stay above the hip line (a low-rise
skirt sits on the hips; one whose top is under them has slipped). ``top_above_cm`` is the 99th
percentile of those panels' draped heights less that line: negative means displaced.
"""

from __future__ import annotations

import numpy as np

__all__ = ["HEM_SHARE", "hang_ratios", "hanging_panels", "support", "top_above_cm"]

HEM_SHARE = 0.25      # the lowest quarter of a panel's flat height is its hem region
UPRIGHT_COS = 0.9     # local y within ~25 degrees of the world's up


def _measurements(body):
    """The body's measurements (the project's default body's without one)."""
    from dresscode.body.measurements import BodyMeasurements

    return getattr(body, "measurements", None) or BodyMeasurements()


def hanging_panels(pattern, body=None) -> tuple[str, ...]:
    """Names of the panels that hang from their top: the bodice and the lower part, upright in the world."""
    from dresscode.garments import attribute_rules as rules
    from dresscode.pattern.geometry import rotation_matrix_xyz

    _, roles, _ = rules.layout(pattern, _measurements(body))
    out = []
    for name, panel in pattern.panels.items():
        up = float(rotation_matrix_xyz(panel.rotation)[1, 1])  # world y of the panel's local y axis
        if roles.get(name) in (rules.Role.BODICE, rules.Role.LOWER) and up >= UPRIGHT_COS:
            out.append(name)
    return tuple(out)


def hang_ratios(garment, vertices: np.ndarray, panels: tuple[str, ...]) -> np.ndarray:
    """(k,) hang ratio of every hem-region vertex of the named panels; vertices (n, 3) m, draped.

    Empty when no named panel is in the garment."""
    out = []
    for i, name in enumerate(garment.panel_names):
        if name not in panels:
            continue
        idx = np.nonzero(garment.vertex_panel == i)[0]
        flat_y = garment.rest[idx, 1]                            # cm, panel-local, y up
        top, height = flat_y.max(), np.ptp(flat_y)
        if height <= 0:
            continue
        hem = flat_y <= flat_y.min() + HEM_SHARE * height
        flat_drop = top - flat_y[hem]                            # cm
        y = vertices[idx, 1] * 100.0                             # cm, draped
        draped_drop = y.max() - y[hem]
        out.append(draped_drop / np.maximum(flat_drop, 1e-6))
    return np.concatenate(out) if out else np.zeros(0)


def support(pattern, body=None) -> tuple[tuple[str, ...], float, str] | None:
    """(the panels whose top holds the garment up, the lowest height in cm of the body frame that top may
    sit at, that line's name): the bodice panels and the bust line when the garment has a bodice, else
    the lower panels and the hip line; None when it has neither (a lone sleeve or band)."""
    from dresscode.garments import attribute_rules as rules

    _, roles, marks = rules.layout(pattern, _measurements(body))
    for role, line, name in ((rules.Role.BODICE, marks.bust_y, "bust"), (rules.Role.LOWER, marks.hip_y, "hips")):
        panels = tuple(n for n, r in roles.items() if r is role)
        if panels:
            return panels, float(line), name
    return None


def top_above_cm(garment, vertices: np.ndarray, panels: tuple[str, ...], line_cm: float) -> float:
    """The 99th percentile of the named panels' draped heights (vertices (n, 3) m) less ``line_cm``, in
    cm; NaN when no named panel is in the garment."""
    index = [i for i, name in enumerate(garment.panel_names) if name in panels]
    mask = np.isin(garment.vertex_panel, index)
    if not mask.any():
        return float("nan")
    return float(np.percentile(vertices[mask, 1] * 100.0, 99) - line_cm)

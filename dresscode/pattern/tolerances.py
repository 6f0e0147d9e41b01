"""Named geometric tolerances and size limits of patterns and their tokens (cm unless noted).

Each tolerance says when two things count as one (a gap that closes a loop, an edge too short to be
an edge, a curve too flat to be a curve) or when a shape counts as broken. The validator's defaults
(:class:`dresscode.pattern.validate.ValidationConfig`) are the first group.

The limits say what no garment on any body needs. Beyond them a file is broken or hostile: a spec
800 km wide once took 23 GB to draw, and coordinates of 1e200 cm make infinite edge lengths. They
keep every step bounded in memory and time: reading refuses a file past the counts before it
converts any curve, and validation refuses coordinates, extents and angles past them, so drawing,
tokenizing and meshing only ever see patterns of at most these sizes.
"""

from __future__ import annotations

# --- validation (ValidationConfig defaults) ------------------------------------------------------
CLOSING_GAP_CM = 1e-6          # consecutive edges must share a vertex index, or end this close (a closed loop)
ZERO_LENGTH_EDGE_CM = 0.05     # a shorter edge counts as zero-length (half a millimetre)
REPEATED_VERTEX_CM = 0.01      # two loop vertices closer than this are the same point
DEGENERATE_AREA_CM2 = 1.0      # a panel smaller than this (cm^2) is degenerate
MAX_CURVATURE = 5.0            # |relative control y| (a fraction of the chord) beyond this is a broken curve
MAX_STITCH_RATIO = 4.5         # longer / shorter stitched edge: the 2021 gathered-skirt templates
                               # (skirt_waistband, wb_dress_sleeveless) reach 4.0 within their ranges

# --- size limits (ValidationConfig defaults; reading applies the counts too) ----------------------
# The largest real patterns: 12 panels, 21 edges in a panel, 146 vertices and 65 stitches in all, a
# panel 130 cm across, world coordinates within 190 cm, angles within 315 degrees, circle radii of 13 cm.
MAX_PANELS = 100               # panels in a pattern (the token format holds far fewer)
MAX_PANEL_VERTICES = 1_000     # vertices of one panel (an outline drawn at 1 mm resolution is still far below)
MAX_PANEL_EDGES = 1_000        # edges of one panel's loop
MAX_VERTICES = 20_000          # vertices of all panels together
MAX_EDGES = 20_000             # edges of all panels together
MAX_STITCHES = 10_000          # stitches: each sews two edges, each edge at most once (MAX_EDGES / 2)
MAX_PANEL_EXTENT_CM = 500.0    # width or height of a panel's vertices: more than any garment on any body
MAX_COORDINATE_CM = 1_000.0    # |x|, |y| of a vertex in its panel, and |x|, |y|, |z| of its placed position
                               # and of the translation: 10 m around the body is room for any garment
MAX_ROTATION_DEG = 720.0       # |Euler angle|: every orientation lies within one turn; past a few turns a
                               # file is broken (the sine of 1e30 degrees carries no precision)
MAX_CIRCLE_RADIUS_CM = 10_000.0  # a GarmentCode circle edge's radius (100 m): such an arc is straight within
                               # 0.3 mm over a 50 cm chord; past it r - sqrt(r^2 - d^2 / 4) cancels to nothing
MAX_CURVED_EDGES = 100         # GarmentCode cubic and circle edges of a file (the largest real one has 20):
                               # converting one that needs all 64 quadratic segments takes up to 0.4 s

# --- reading spec files --------------------------------------------------------------------------
CURVE_TOLERANCE_CM = 0.1       # max deviation of cubic / circular edges converted to quadratics (1 mm)
CIRCLE_RADIUS_SLACK_CM = 1e-3  # a circle's radius may fall this short of half its chord (rounding in files)

# --- geometry ------------------------------------------------------------------------------------
LOWEST_LEFT_DECIMALS = 6       # x + y rounded to this many decimals (1e-6 cm) before the lowest-left vertex
                               # is picked: a near-tie goes to the earlier vertex, stable under tiny tilts
COLLINEAR_CM2 = 1e-12          # three points are collinear (no circle through them) where 4 x their triangle's
                               # area (cm^2) is below this
CROSSING_EXTENT_CM = 1e-9      # floor of an outline's extent in the segment-crossing test
CROSSING_RELATIVE = 1e-12      # two segments cross only where both orientation products are below
                               # -(extent^2 x this): touching or collinear segments do not
GIMBAL_LOCK = 1e-9             # |sin(y angle)| this close to 1 is gimbal lock: the x angle takes all (unitless)
RATIO_FLOOR_CM = 1e-12         # the shorter length of a length ratio is floored at this (no division by 0)

# --- tokens --------------------------------------------------------------------------------------
STRAIGHT_CY = 5e-3             # |relative control y| below this decodes as a straight edge (0.5% of its length)
MERGED_STRAIGHT_CY = 1e-4      # an edge merged by simplification this flat is written straight
SIMPLIFY_TOLERANCE_CM = 0.3    # a merged edge stays this close to the two it replaces
STITCH_TAG_DISTANCE_CM = 10.0  # decoding pairs flagged edges whose stitch tags are at most this far apart
ZERO_QUATERNION = 1e-9         # a decoded quaternion shorter than this (unitless) is read as no rotation

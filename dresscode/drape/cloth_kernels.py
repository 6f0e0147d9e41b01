"""Warp kernels of the drape solver: what newton's VBD cloth does not do for us.

- seam closing: rest lengths of the seam springs ramped to zero (``scale_rest_lengths``);
- body collision through ``wp.Mesh`` queries: a hard projection of particles that ended up inside a
  collider (newton's soft contacts only see particles within contact distance of the surface);
- the VBD iteration's starting point (``adaptive_initial_displacement``): the VBD paper's adaptive
  initialization, which newton's solver does not offer (it always starts at the inertial target);
- air damping, and the measures of the gates: signed distance to the body, triangle pairs that
  intersect (self-collision count).

``@wp.func`` helpers first, then ``@wp.kernel``s (typed arguments, ``tid = wp.tid()`` first). The
arrays belong to :class:`dresscode.drape.solver.ClothSolver`.
"""

from __future__ import annotations

import warp as wp

SIGN_PARITY = wp.constant(0)   # watertight collider (the body): inside by ray parity
SIGN_NORMAL = wp.constant(1)   # open collider (a draped garment): side by the angle-weighted normal


@wp.func
def mesh_signed_point(mesh: wp.uint64, p: wp.vec3, max_dist: float, sign_method: int):
    """Closest point on ``mesh`` within ``max_dist`` and the signed distance (negative inside).

    Returns (found, signed distance, closest point, outward unit normal at p)."""
    if sign_method == SIGN_PARITY:
        q = wp.mesh_query_point_sign_parity(mesh, p, max_dist)
    else:
        q = wp.mesh_query_point_sign_normal(mesh, p, max_dist)
    closest = wp.vec3(0.0)
    normal = wp.vec3(0.0, 1.0, 0.0)
    d = max_dist
    if q.result:
        closest = wp.mesh_eval_position(mesh, q.face, q.u, q.v)
        delta = p - closest
        dist = wp.length(delta)
        d = dist * q.sign
        if dist > 1.0e-9:
            normal = delta / dist * q.sign
        else:
            normal = wp.mesh_eval_face_normal(mesh, q.face)
    return q.result, d, closest, normal


@wp.func
def shares_vertex(a: wp.vec3i, b: wp.vec3i) -> bool:
    for i in range(3):
        for j in range(3):
            if a[i] == b[j]:
                return True
    return False


@wp.kernel
def scale_rest_lengths(initial: wp.array[float], scale: wp.array[float], rest: wp.array[float]):
    """rest = initial * scale[0]: the seam-spring ramp (scale goes 1 -> 0 while sewing)."""
    tid = wp.tid()
    rest[tid] = initial[tid] * scale[0]


@wp.kernel
def adaptive_initial_displacement(
    qd: wp.array[wp.vec3],
    qd_prev: wp.array[wp.vec3],
    inv_mass: wp.array[float],
    particle_world: wp.array[wp.int32],
    gravity: wp.array[wp.vec3],
    dt: float,
    displacements: wp.array[wp.vec3],
):
    """Start a VBD step at x + dt v + dt^2 a~ instead of the inertial target x + dt v + dt^2 g.

    a~ is the previous step's acceleration along gravity, clamped to [0, |g|] (Chen et al. 2024,
    "Vertex Block Descent", adaptive initialization): a falling particle starts where gravity takes
    it, a resting one where it is. Starting resting cloth at the inertial target costs every step a
    sag of dt^2 g that the few Gauss-Seidel sweeps cannot remove along a long hanging panel: the
    cloth then rests as if gravity were several times stronger (25 % edge stretch on the straps of
    a sleeveless dress at 2 cm). The target itself is unchanged, so the converged step is too.
    ``qd_prev`` (the velocity at the previous step's start) is updated here."""
    tid = wp.tid()
    v = qd[tid]
    a = (v - qd_prev[tid]) / dt
    qd_prev[tid] = v
    if inv_mass[tid] == 0.0:
        displacements[tid] = wp.vec3(0.0)
        return
    g = gravity[particle_world[tid]]
    g_len = wp.length(g)
    a_g = wp.vec3(0.0)
    if g_len > 0.0:
        g_hat = g / g_len
        a_g = g_hat * wp.clamp(wp.dot(a, g_hat), 0.0, g_len)
    displacements[tid] = (v + a_g * dt) * dt


@wp.kernel
def damp_velocities(qd: wp.array[wp.vec3], factor: float):
    """Air damping: every velocity times ``factor`` (= exp(-c dt))."""
    tid = wp.tid()
    qd[tid] = qd[tid] * factor


@wp.kernel
def project_out_of_mesh(
    mesh: wp.uint64,
    sign_method: int,
    max_depth: float,
    clearance: float,
    mass: wp.array[float],
    q: wp.array[wp.vec3],
    qd: wp.array[wp.vec3],
):
    """Move particles found inside a collider (up to ``max_depth`` deep) to ``clearance`` outside it,
    and drop their velocity into the surface. Kinematic particles (mass 0) stay put."""
    tid = wp.tid()
    if mass[tid] == 0.0:
        return
    p = q[tid]
    found, d, closest, n = mesh_signed_point(mesh, p, max_depth, sign_method)
    if found and d < 0.0:
        q[tid] = closest + n * clearance
        v = qd[tid]
        vn = wp.dot(v, n)
        if vn < 0.0:
            qd[tid] = v - vn * n


@wp.kernel
def signed_distances(mesh: wp.uint64, sign_method: int, max_dist: float, points: wp.array[wp.vec3],
                     out: wp.array[float]):
    """Signed distance of every point to the mesh (negative inside), clamped to +-max_dist."""
    tid = wp.tid()
    found, d, closest, n = mesh_signed_point(mesh, points[tid], max_dist, sign_method)
    out[tid] = d


@wp.func
def segment_crosses_triangle(p: wp.vec3, q: wp.vec3, a: wp.vec3, b: wp.vec3, c: wp.vec3) -> bool:
    """Whether the segment p-q passes through the triangle a-b-c: its ends strictly on opposite sides of
    the triangle's plane, and the crossing point inside the triangle (its edges included). Scale-free:
    no absolute tolerance, so cloth layers resting millimetres apart do not count (``wp.intersect_tri_tri``
    takes triangles within about 3 mm of each other's plane at 2 cm edges for coplanar, and then counts
    their overlap seen along the normal: two touching layers read as hundreds of crossings)."""
    n = wp.cross(b - a, c - a)
    dp = wp.dot(p - a, n)
    dq = wp.dot(q - a, n)
    if dp * dq >= 0.0:
        return False
    x = p + (dp / (dp - dq)) * (q - p)
    return (wp.dot(wp.cross(b - a, x - a), n) >= 0.0 and wp.dot(wp.cross(c - b, x - b), n) >= 0.0
            and wp.dot(wp.cross(a - c, x - c), n) >= 0.0)


@wp.func
def triangles_cross(a: wp.vec3, b: wp.vec3, c: wp.vec3, d: wp.vec3, e: wp.vec3, f: wp.vec3) -> bool:
    """Whether triangles a-b-c and d-e-f pass through each other: an edge of one crosses the other (two
    triangles that are not coplanar and intersect do so along a segment whose ends lie on such edges)."""
    return (segment_crosses_triangle(d, e, a, b, c) or segment_crosses_triangle(e, f, a, b, c)
            or segment_crosses_triangle(f, d, a, b, c) or segment_crosses_triangle(a, b, d, e, f)
            or segment_crosses_triangle(b, c, d, e, f) or segment_crosses_triangle(c, a, d, e, f))


@wp.kernel
def count_triangle_intersections(
    mesh: wp.uint64,
    points: wp.array[wp.vec3],
    faces: wp.array[wp.vec3i],
    count: wp.array[int],
    hits: wp.array[int],
):
    """Triangle pairs (i < j) that share no vertex and intersect: the self-collision count, and per
    triangle the number of pairs it is in (``hits``: where the intersections are)."""
    tid = wp.tid()
    f = faces[tid]
    a, b, c = points[f[0]], points[f[1]], points[f[2]]
    lo = wp.min(wp.min(a, b), c)
    hi = wp.max(wp.max(a, b), c)
    query = wp.mesh_query_aabb(mesh, lo, hi)
    j = int(0)
    while wp.mesh_query_aabb_next(query, j):
        if j > tid:
            g = faces[j]
            if not shares_vertex(f, g):
                if triangles_cross(a, b, c, points[g[0]], points[g[1]], points[g[2]]):
                    wp.atomic_add(count, 0, 1)
                    wp.atomic_add(hits, tid, 1)
                    wp.atomic_add(hits, j, 1)

"""Polygon simplification kernels over flat vertex arrays (layout of :mod:`floesim.geometry.polygons`).

Two steps, each a numba kernel with a shapely reference in
``tests/test_simplification.py``, and an inner fallback:

* :func:`douglas_peucker_rings` — top-down Douglas–Peucker on closed rings,
  greedy in the order of deviation: starting from vertex 0 and the vertex
  farthest from it, the dropped vertex farthest from its chord (distance to
  the chord *segment*, m) is kept next, until the ring has ``max_vertices``
  vertices or no dropped vertex deviates more than ``tolerance`` (m); with
  a ``cap`` (m) refinement goes on past ``max_vertices`` while a dropped
  vertex deviates more than the cap (accuracy over the vertex budget).
  Because vertices are added in decreasing order of deviation, the result
  with ``k`` vertices is the best this greedy order gives for ``k``, and
  its reported deviation bounds the discrete Hausdorff distance to the
  original (kept vertices lie on the original ring; every dropped vertex
  lies within the deviation of its chord).
* :func:`restore_area` — an area-preserving correction: every edge of the
  simplified ring is moved along its outward normal by the same distance
  ``δ`` (a mitred parallel offset, vertex count unchanged), with ``δ``
  solved exactly from the area, which is a quadratic in ``δ``
  (``A(δ) = A + B δ + C δ²``, shoelace of the offset vertices).  So the
  simplified ring has the original area to round-off and the thickness fix
  of a simplified floe is then nil; the shift is about ``ΔA / perimeter``.

* :func:`ear_clip_rings` — vertices removed least area first (Visvalingam–Whyatt) until the
  ring has ``max_vertices`` vertices, a reflex vertex only where the triangle it adds is open
  water: the result overlaps no neighbour more than the original does; for a floe whose
  neighbours fill its notches, where every Douglas–Peucker ring would push into them.

Neither of the first two kernels checks that the result is a simple polygon: callers test
validity (shapely) and fall back.
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True)
def _farthest(px, py, base, n, s, e):
    """Interior vertex of ring chain ``s → e`` (indices mod n) farthest from segment s–e, and its distance."""
    ax = px[base + s]
    ay = py[base + s]
    dx = px[base + e] - ax
    dy = py[base + e] - ay
    ll = dx * dx + dy * dy
    best = -1
    dist = -1.0
    k = (s + 1) % n
    while k != e:
        qx = px[base + k] - ax
        qy = py[base + k] - ay
        t = (qx * dx + qy * dy) / ll if ll > 0.0 else 0.0
        if t < 0.0:
            t = 0.0
        elif t > 1.0:
            t = 1.0
        rx = qx - t * dx
        ry = qy - t * dy
        d = rx * rx + ry * ry
        if d > dist:
            dist = d
            best = k
        k = (k + 1) % n
    return best, math.sqrt(dist) if best >= 0 else 0.0


@numba.njit(cache=True)
def douglas_peucker_rings(px, py, offsets, max_vertices, tolerance, cap=np.inf):
    """Greedy top-down Douglas–Peucker of each ring (see module docstring).

    ``max_vertices`` (>= 3) bounds the kept vertices of a ring; ``tolerance``
    (m, >= 0, one per ring) stops refinement once no dropped vertex deviates more;
    ``cap`` (m, scalar) keeps refining past ``max_vertices`` while one deviates more than it.
    Returns ``keep`` (bool per vertex) and ``deviation`` (m per ring: the
    largest distance of a dropped vertex from its chord, 0 if none dropped).
    Rings of 3 or fewer vertices are kept whole.
    """
    npoly = offsets.shape[0] - 1
    keep = np.zeros(px.shape[0], dtype=np.bool_)
    deviation = np.zeros(npoly)
    for p in range(npoly):
        base = offsets[p]
        n = offsets[p + 1] - base
        if n <= 3 or max_vertices >= n and tolerance[p] <= 0.0:
            keep[base:base + n] = True
            continue
        # Second anchor: the vertex farthest from vertex 0.
        far = 1
        dmax = -1.0
        for k in range(1, n):
            d = (px[base + k] - px[base]) ** 2 + (py[base + k] - py[base]) ** 2
            if d > dmax:
                dmax = d
                far = k
        seg_s = np.empty(n, dtype=np.int64)
        seg_e = np.empty(n, dtype=np.int64)
        seg_b = np.empty(n, dtype=np.int64)
        seg_d = np.empty(n)
        keep[base] = True
        keep[base + far] = True
        seg_s[0], seg_e[0] = 0, far
        seg_s[1], seg_e[1] = far, 0
        nseg = 2
        for q in range(2):
            seg_b[q], seg_d[q] = _farthest(px, py, base, n, seg_s[q], seg_e[q])
        kept = 2
        while True:
            q = 0
            for r in range(1, nseg):
                if seg_d[r] > seg_d[q]:
                    q = r
            if seg_b[q] < 0:
                break  # every vertex kept
            # A ring needs 3 vertices whatever the tolerance.
            if kept >= 3 and (seg_d[q] <= tolerance[p] or kept >= max_vertices and seg_d[q] <= cap):
                break
            b = seg_b[q]
            keep[base + b] = True
            kept += 1
            e = seg_e[q]
            seg_e[q] = b
            seg_b[q], seg_d[q] = _farthest(px, py, base, n, seg_s[q], b)
            seg_s[nseg], seg_e[nseg] = b, e
            seg_b[nseg], seg_d[nseg] = _farthest(px, py, base, n, b, e)
            nseg += 1
        worst = 0.0
        for r in range(nseg):
            if seg_b[r] >= 0 and seg_d[r] > worst:
                worst = seg_d[r]
        deviation[p] = worst
    return keep, deviation


@numba.njit(cache=True)
def restore_area(px, py, offsets, target_area, max_shift):
    """Mitred parallel offset of each CCW ring so that its area is ``target_area`` (m²).

    Returns ``qx, qy`` (the offset vertices), ``delta`` (m per ring, the edge
    offset, positive outward), ``shift`` (m per ring, the largest vertex
    displacement) and ``ok`` (bool per ring).  A ring is not
    changed (``ok`` False, ``qx = px``) when a vertex would move more than
    ``max_shift`` (m: needle-sharp corners, whose mitre is long) or the
    quadratic has no real root.
    """
    npoly = offsets.shape[0] - 1
    qx = px.copy()
    qy = py.copy()
    delta = np.zeros(npoly)
    moved = np.zeros(npoly)
    ok = np.zeros(npoly, dtype=np.bool_)
    for p in range(npoly):
        base = offsets[p]
        n = offsets[p + 1] - base
        mx = np.empty(n)
        my = np.empty(n)
        good = True
        for k in range(n):
            a = base + (k - 1) % n
            b = base + k
            c = base + (k + 1) % n
            ex0 = px[b] - px[a]
            ey0 = py[b] - py[a]
            ex1 = px[c] - px[b]
            ey1 = py[c] - py[b]
            l0 = math.sqrt(ex0 * ex0 + ey0 * ey0)
            l1 = math.sqrt(ex1 * ex1 + ey1 * ey1)
            if l0 == 0.0 or l1 == 0.0:
                good = False
                break
            # Outward unit normals of the two edges at vertex k (CCW ring).
            n0x, n0y = ey0 / l0, -ex0 / l0
            n1x, n1y = ey1 / l1, -ex1 / l1
            den = 1.0 + n0x * n1x + n0y * n1y
            if den < 1e-12:
                good = False
                break
            mx[k] = (n0x + n1x) / den
            my[k] = (n0y + n1y) / den
        if not good:
            continue
        a0 = 0.0
        b1 = 0.0
        c2 = 0.0
        ox = px[base]
        oy = py[base]
        for k in range(n):
            k1 = (k + 1) % n
            x0 = px[base + k] - ox
            y0 = py[base + k] - oy
            x1 = px[base + k1] - ox
            y1 = py[base + k1] - oy
            a0 += x0 * y1 - x1 * y0
            b1 += x0 * my[k1] - mx[k1] * y0 + mx[k] * y1 - x1 * my[k]
            c2 += mx[k] * my[k1] - mx[k1] * my[k]
        a0 *= 0.5
        b1 *= 0.5
        c2 *= 0.5
        gap = target_area[p] - a0
        disc = b1 * b1 + 4.0 * c2 * gap
        if disc < 0.0 or b1 <= 0.0:
            continue
        # Root of c2 d^2 + b1 d - gap = 0 nearest zero, in the cancellation-free form.
        d = 2.0 * gap / (b1 + math.sqrt(disc))
        shift = 0.0
        for k in range(n):
            s = abs(d) * math.sqrt(mx[k] * mx[k] + my[k] * my[k])
            if s > shift:
                shift = s
        moved[p] = shift
        if shift > max_shift[p]:
            continue
        for k in range(n):
            qx[base + k] = px[base + k] + d * mx[k]
            qy[base + k] = py[base + k] + d * my[k]
        delta[p] = d
        ok[p] = True
    return qx, qy, delta, moved, ok


@numba.njit(cache=True)
def _segment_distance(x, y, ax, ay, bx, by):
    dx = bx - ax
    dy = by - ay
    ll = dx * dx + dy * dy
    t = ((x - ax) * dx + (y - ay) * dy) / ll if ll > 0.0 else 0.0
    t = min(1.0, max(0.0, t))
    rx = x - ax - t * dx
    ry = y - ay - t * dy
    return math.sqrt(rx * rx + ry * ry)


@numba.njit(cache=True)
def hausdorff_bound(px, py, offsets, keep, qx, qy):
    """Upper bound (m per ring) of the Hausdorff distance between each ring and its simplification.

    The simplified ring has the vertices ``keep`` of the original (``qx, qy``
    their possibly offset positions, flat in ring order; vertex 0 of every
    ring is kept, as :func:`douglas_peucker_rings` does).  The bound is the
    largest of: the distance of each dropped vertex to its chord ``q_s q_e``
    (the kept vertices around it), and the shift ``|q_s − p_s|`` of each kept
    vertex.  It bounds the continuous distance both ways: the original chain
    between ``p_s`` and ``p_e`` is a path whose points all lie within the
    vertex bound of the chord (distance to a segment is convex along an
    edge), and whose projection covers the chord except for end pieces
    within the shift of ``p_s``, ``p_e``.
    """
    npoly = offsets.shape[0] - 1
    out = np.zeros(npoly)
    w = 0
    for p in range(npoly):
        base = offsets[p]
        n = offsets[p + 1] - base
        first = w
        m = 0
        for k in range(n):
            if keep[base + k]:
                m += 1
        worst = 0.0
        j = -1  # index (within the ring's kept list) of the last kept vertex
        for k in range(n):
            i = base + k
            if keep[i]:
                j += 1
                d = math.sqrt((qx[first + j] - px[i]) ** 2 + (qy[first + j] - py[i]) ** 2)
            else:
                a = first + j
                b = first + (j + 1) % m
                d = _segment_distance(px[i], py[i], qx[a], qy[a], qx[b], qy[b])
            if d > worst:
                worst = d
        out[p] = worst
        w += m
    return out


@numba.njit(cache=True, inline="always")
def _orient(ax, ay, bx, by, cx, cy):
    """Twice the signed area of triangle a, b, c (> 0: counter-clockwise)."""
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)


@numba.njit(cache=True)
def _segments_meet(ax, ay, bx, by, cx, cy, dx, dy, eps):
    """Whether closed segments a-b and c-d meet (touching counts; ``eps``: slack of the
    orientation tests, m²)."""
    d1 = _orient(ax, ay, bx, by, cx, cy)
    d2 = _orient(ax, ay, bx, by, dx, dy)
    d3 = _orient(cx, cy, dx, dy, ax, ay)
    d4 = _orient(cx, cy, dx, dy, bx, by)
    if ((d1 > eps and d2 > eps) or (d1 < -eps and d2 < -eps)
            or (d3 > eps and d4 > eps) or (d3 < -eps and d4 < -eps)):
        return False
    # Collinear (or nearly): the boxes must overlap.
    return (min(ax, bx) <= max(cx, dx) + 1e-9 and min(cx, dx) <= max(ax, bx) + 1e-9
            and min(ay, by) <= max(cy, dy) + 1e-9 and min(cy, dy) <= max(ay, by) + 1e-9)


@numba.njit(cache=True)
def _in_triangle(ax, ay, bx, by, cx, cy, qx, qy, eps):
    """Whether point q is in the closed counter-clockwise triangle a, b, c (slack ``eps``, m²)."""
    return (_orient(ax, ay, bx, by, qx, qy) >= -eps and _orient(bx, by, cx, cy, qx, qy) >= -eps
            and _orient(cx, cy, ax, ay, qx, qy) >= -eps)


@numba.njit(cache=True)
def _in_ring(x, y, s, e, sx, sy, qx, qy):
    """Whether point q is inside the ring of vertices ``s:e`` of ``x, y`` moved by ``(sx, sy)`` (crossings)."""
    inside = False
    n = e - s
    for k in range(n):
        x0 = x[s + k] + sx
        y0 = y[s + k] + sy
        k1 = k + 1 if k + 1 < n else 0
        x1 = x[s + k1] + sx
        y1 = y[s + k1] + sy
        if (y0 > qy) != (y1 > qy) and qx < x0 + (qy - y0) * (x1 - x0) / (y1 - y0):
            inside = not inside
    return inside


@numba.njit(cache=True)
def _triangle_free(ax, ay, bx, by, cx, cy, nb_x, nb_y, nb_off, nbs, nb_sx, nb_sy, r0, r1, eps):
    """Whether the counter-clockwise triangle a, b, c meets none of the neighbour rings
    ``nbs[r0:r1]`` (indices into ``nb_x, nb_y, nb_off``, each moved by ``nb_sx, nb_sy``): no
    neighbour edge meets a side, no neighbour vertex in it, the triangle not inside a neighbour."""
    tx0 = min(ax, bx, cx)
    tx1 = max(ax, bx, cx)
    ty0 = min(ay, by, cy)
    ty1 = max(ay, by, cy)
    for r in range(r0, r1):
        q = nbs[r]
        s = nb_off[q]
        e = nb_off[q + 1]
        sx = nb_sx[r]
        sy = nb_sy[r]
        n = e - s
        for k in range(n):
            x = nb_x[s + k] + sx
            y = nb_y[s + k] + sy
            if (x >= tx0 - 1e-9 and x <= tx1 + 1e-9 and y >= ty0 - 1e-9 and y <= ty1 + 1e-9
                    and _in_triangle(ax, ay, bx, by, cx, cy, x, y, eps)):
                return False
        for k in range(n):
            k1 = k + 1 if k + 1 < n else 0
            x0 = nb_x[s + k] + sx
            y0 = nb_y[s + k] + sy
            x1 = nb_x[s + k1] + sx
            y1 = nb_y[s + k1] + sy
            if max(x0, x1) < tx0 or min(x0, x1) > tx1 or max(y0, y1) < ty0 or min(y0, y1) > ty1:
                continue
            if (_segments_meet(ax, ay, bx, by, x0, y0, x1, y1, eps) or _segments_meet(bx, by, cx, cy, x0, y0, x1, y1, eps)
                    or _segments_meet(cx, cy, ax, ay, x0, y0, x1, y1, eps)):
                return False
        if _in_ring(nb_x, nb_y, s, e, sx, sy, (ax + bx + cx) / 3.0, (ay + by + cy) / 3.0):
            return False
    return True


@numba.njit(cache=True)
def _removal_cost(px, py, base, prv, nxt, v, cap, eps, nb_x, nb_y, nb_off, nbs, nb_sx, nb_sy, r0, r1):
    """Area (twice, m²) that removing ring vertex ``v`` cuts off or adds — the triangle
    ``prv[v], v, nxt[v]`` — or ``inf`` if it may not go: another vertex of the ring on or in the
    triangle (the new edge would cross the boundary), a reflex vertex whose triangle (added
    area) meets a neighbour ring, or the vertex farther than ``cap`` (m) from the new edge."""
    a = prv[v]
    b = nxt[v]
    ax = px[base + a]
    ay = py[base + a]
    vx = px[base + v]
    vy = py[base + v]
    bx = px[base + b]
    by = py[base + b]
    cross = _orient(ax, ay, vx, vy, bx, by)
    if cross == 0.0 and (vx - ax) * (bx - vx) + (vy - ay) * (by - vy) <= 0.0:
        return np.inf  # a spike folding back on itself
    chord = math.sqrt((bx - ax) ** 2 + (by - ay) ** 2)
    if chord == 0.0 or abs(cross) / chord > cap:
        return np.inf
    convex = cross >= 0.0
    k = nxt[b]
    while k != a:
        qx = px[base + k]
        qy = py[base + k]
        held = (_in_triangle(ax, ay, vx, vy, bx, by, qx, qy, eps) if convex
                else _in_triangle(ax, ay, bx, by, vx, vy, qx, qy, eps))
        if held:
            return np.inf
        k = nxt[k]
    if not convex and not _triangle_free(ax, ay, bx, by, vx, vy, nb_x, nb_y, nb_off, nbs, nb_sx, nb_sy, r0, r1, eps):
        return np.inf
    return abs(cross)


@numba.njit(cache=True)
def ear_clip_rings(px, py, offsets, max_vertices, cap, nb_x, nb_y, nb_off, nb_start, nbs, nb_sx, nb_sy):
    """Remove vertices of each CCW ring, least area first, until it has ``max_vertices``, never
    into a neighbour (Visvalingam–Whyatt's effective-area order, constrained).

    A vertex goes with the triangle it makes with its two neighbours along the ring: a convex
    vertex cuts that triangle off (always allowed when no other vertex of the ring is in it: the
    new edge stays inside), a reflex vertex adds it — allowed only where the triangle meets none
    of the ring's neighbour rings (``nbs[nb_start[p]:nb_start[p + 1]]``: indices into the flat
    rings ``nb_x, nb_y, nb_off``, each moved by ``nb_sx, nb_sy``, m; the same frame as
    ``px, py``), i.e. fills open water.  So the result is a simple polygon that overlaps no
    neighbour more than the original did, and cutting and filling balance the area where the
    water allows.  A simple polygon of more than 3 vertices always has two ears (Meisters'
    theorem), so the bound is reached unless ``cap`` (m, the largest distance of a removed vertex
    from its new edge) forbids it.  Vertex 0 is always kept (as :func:`douglas_peucker_rings`
    does: :func:`hausdorff_bound` then applies).  ``max_vertices`` >= 3.  Returns ``keep``
    (bool per vertex).
    """
    npoly = offsets.shape[0] - 1
    keep = np.ones(px.shape[0], dtype=np.bool_)
    for p in range(npoly):
        base = offsets[p]
        n = offsets[p + 1] - base
        if n <= max_vertices:
            continue
        r0 = nb_start[p]
        r1 = nb_start[p + 1]
        x0 = px[base]
        x1 = px[base]
        y0 = py[base]
        y1 = py[base]
        for k in range(n):
            x0 = min(x0, px[base + k])
            x1 = max(x1, px[base + k])
            y0 = min(y0, py[base + k])
            y1 = max(y1, py[base + k])
        extent = max(x1 - x0, y1 - y0)
        eps = 1e-12 * extent * (extent + max(abs(x0), abs(x1), abs(y0), abs(y1)))  # slack of the cross products (m²)
        prv = np.empty(n, dtype=np.int64)
        nxt = np.empty(n, dtype=np.int64)
        for k in range(n):
            prv[k] = k - 1 if k > 0 else n - 1
            nxt[k] = k + 1 if k + 1 < n else 0
        value = np.full(n, np.inf)
        for k in range(1, n):
            value[k] = _removal_cost(px, py, base, prv, nxt, k, cap, eps, nb_x, nb_y, nb_off, nbs, nb_sx, nb_sy, r0, r1)
        left = n
        while left > max_vertices:
            v = 1
            for k in range(2, n):
                if value[k] < value[v]:
                    v = k
            if value[v] == np.inf:
                # A removal only unblocks others (fewer vertices to hold): look at all again once.
                for k in range(1, n):
                    if keep[base + k]:
                        value[k] = _removal_cost(px, py, base, prv, nxt, k, cap, eps, nb_x, nb_y, nb_off, nbs,
                                                 nb_sx, nb_sy, r0, r1)
                        if value[k] < value[v]:
                            v = k
                if value[v] == np.inf:
                    break  # nothing may go within the cap
            keep[base + v] = False
            value[v] = np.inf
            a = prv[v]
            b = nxt[v]
            nxt[a] = b
            prv[b] = a
            left -= 1
            if a != 0:
                value[a] = _removal_cost(px, py, base, prv, nxt, a, cap, eps, nb_x, nb_y, nb_off, nbs, nb_sx, nb_sy,
                                         r0, r1)
            if b != 0:
                value[b] = _removal_cost(px, py, base, prv, nxt, b, cap, eps, nb_x, nb_y, nb_off, nbs, nb_sx, nb_sy,
                                         r0, r1)
    return keep


def no_neighbours(npoly: int):
    """The neighbour arguments of :func:`ear_clip_rings` for rings without neighbours (open water all round)."""
    empty_f = np.zeros(0)
    return empty_f, empty_f, np.zeros(1, np.int64), np.zeros(npoly + 1, np.int64), np.zeros(0, np.int64), empty_f, empty_f

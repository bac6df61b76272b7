"""Compiled (numba) contact coordinates from tactile data on the built-in surfaces: the
charts of :mod:`motion.surfaces` (sphere, ellipsoid, plane, cylinder), their local
geometry and inverse Gauss maps, and :func:`motion.contact_kinematics.contact_from_tactile`
for every finger of a tick in one call.

Each kernel computes the formulas of the Python method it names (the reference, tested
against it).  Local geometries come out packed as ``motion.surfaces.LocalGeometry.packed``
(point, Gauss frame row by row, metric, curvature, torsion).  Compiled on first call and
cached on disk (``cache=True``).
"""

from __future__ import annotations

import math
from typing import cast

import numpy as np
from numba import njit

from motion.surfaces import Cylinder, Ellipsoid, Plane, Sphere, Surface

#: Surface codes of the kernels.
SPHERE, ELLIPSOID, PLANE, CYLINDER = 0, 1, 2, 3


def surface_code(surface: Surface) -> tuple[int, np.ndarray] | None:
    """(code, parameters) of a built-in surface for the kernels; None for any other
    (a subclass included: it may override its chart)."""
    kind = type(surface)
    if kind is Sphere:
        return SPHERE, np.full(3, cast(Sphere, surface).radius)
    if kind is Ellipsoid:
        return ELLIPSOID, cast(Ellipsoid, surface).axes.copy()
    if kind is Plane:
        return PLANE, np.zeros(3)
    if kind is Cylinder:
        return CYLINDER, np.array([cast(Cylinder, surface).radius, 0.0, 0.0])
    return None


@njit(cache=True)
def chart(kind, params, u, v, d):
    """(c, c_u, c_v, c_uu, c_uv, c_vv) at (u, v) into the rows of d (6 × 3): the charts of
    ``Sphere``/``Ellipsoid`` (``motion.surfaces._ellipsoid_chart``), ``Plane`` and ``Cylinder``."""
    d[:, :] = 0.0
    if kind == PLANE:
        d[0, 0], d[0, 1] = u, v
        d[1, 0] = 1.0
        d[2, 1] = 1.0
    elif kind == CYLINDER:
        r = params[0]
        c, s = math.cos(u), math.sin(u)
        d[0, 0], d[0, 1], d[0, 2] = r * c, r * s, v
        d[1, 0], d[1, 1] = -r * s, r * c
        d[2, 2] = 1.0
        d[3, 0], d[3, 1] = -r * c, -r * s
    else:
        a, b, c = params[0], params[1], params[2]
        cu, su, cv, sv = math.cos(u), math.sin(u), math.cos(v), math.sin(v)
        d[0, 0], d[0, 1], d[0, 2] = a * cu * cv, -b * cu * sv, c * su
        d[1, 0], d[1, 1], d[1, 2] = -a * su * cv, b * su * sv, c * cu
        d[2, 0], d[2, 1] = -a * cu * sv, -b * cu * cv
        d[3, 0], d[3, 1], d[3, 2] = -a * cu * cv, b * cu * sv, -c * su
        d[4, 0], d[4, 1] = a * su * sv, b * su * cv
        d[5, 0], d[5, 1] = -a * cu * cv, b * cu * sv


@njit(cache=True)
def local_geometry(d, out):
    """Point, Gauss frame, metric, curvature and torsion from the chart's derivatives d
    (:meth:`motion.surfaces.Surface._local`), packed into ``out`` (22,).  False where the
    chart is singular."""
    a0, a1, a2 = d[1, 0], d[1, 1], d[1, 2]
    b0, b1, b2 = d[2, 0], d[2, 1], d[2, 2]
    ncu = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
    if not ncu > 0.0:
        return False
    x0, x1, x2 = a0 / ncu, a1 / ncu, a2 / ncu
    xcv = x0 * b0 + x1 * b1 + x2 * b2
    y0, y1, y2 = b0 - x0 * xcv, b1 - x1 * xcv, b2 - x2 * xcv
    ny = math.sqrt(y0 * y0 + y1 * y1 + y2 * y2)
    if not ny >= 1e-12:
        return False
    y0, y1, y2 = y0 / ny, y1 / ny, y2 / ny
    z0, z1, z2 = x1 * y2 - x2 * y1, x2 * y0 - x0 * y2, x0 * y1 - x1 * y0
    m, n, l = 1.0 / ncu, -xcv / (ncu * ny), 1.0 / ny  # M⁻¹ = [[m, n], [0, l]]
    e = z0 * d[3, 0] + z1 * d[3, 1] + z2 * d[3, 2]  # II_jk = z·c_jk
    f = z0 * d[4, 0] + z1 * d[4, 1] + z2 * d[4, 2]
    g = z0 * d[5, 0] + z1 * d[5, 1] + z2 * d[5, 2]
    h0, h1, h3 = e * m, e * n + f * l, f * n + g * l
    k01 = -(m * h1)
    t0 = (y0 * d[3, 0] + y1 * d[3, 1] + y2 * d[3, 2]) / ncu
    t1 = (y0 * d[4, 0] + y1 * d[4, 1] + y2 * d[4, 2]) / ncu
    out[0], out[1], out[2] = d[0, 0], d[0, 1], d[0, 2]
    out[3], out[4], out[5] = x0, y0, z0
    out[6], out[7], out[8] = x1, y1, z1
    out[9], out[10], out[11] = x2, y2, z2
    out[12], out[13], out[14], out[15] = ncu, xcv, 0.0, ny
    out[16], out[17], out[18], out[19] = -(m * h0), k01, k01, -(n * h1 + l * h3)
    out[20], out[21] = t0 * m, t0 * n + t1 * l
    return True


@njit(cache=True)
def _unit(n0, n1, n2):
    """n/‖n‖ and whether n is a nonzero finite vector (``motion.surfaces._unit``)."""
    norm = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
    if not (math.isfinite(norm) and norm >= 1e-12):
        return 0.0, 0.0, 0.0, False
    return n0 / norm, n1 / norm, n2 / norm, True


@njit(cache=True)
def locate(kind, params, p0, p1, p2, n0, n1, n2):
    """(u, v, ok): the chart coordinates of a surface point from the point and the
    outward unit normal there (the surfaces' ``locate(point=…, normal=…)``)."""
    if kind == PLANE:
        return p0, p1, math.isfinite(p0) and math.isfinite(p1) and math.isfinite(p2)
    n0, n1, n2, ok = _unit(n0, n1, n2)
    if kind == CYLINDER:
        return math.atan2(n1, n0), p2, ok
    if kind == ELLIPSOID:
        a, b, c = params[0], params[1], params[2]
        d0, d1, d2 = a * a * n0, b * b * n1, c * c * n2
        scale = math.sqrt(n0 * d0 + n1 * d1 + n2 * d2)
        s0, s1, s2 = d0 / scale / a, d1 / scale / b, d2 / scale / c
        return math.asin(min(max(s2, -1.0), 1.0)), math.atan2(-s1, s0), ok
    return math.asin(min(max(n2, -1.0), 1.0)), math.atan2(-n1, n0), ok


@njit(cache=True)
def tactile_contacts(
    kind_o, params_o, kinds_f, params_f, points, normals, g_op, g_pf, alphas, psis, geo_o, geo_f
):
    """:func:`motion.contact_kinematics.contact_from_tactile` for k fingers at once: from
    the contact points and unit inward normals (k × 3, object frame), g_op = g_po⁻¹ and
    the fingertip poses g_pf (k × 4 × 4), the contact coordinates (α_f, α_o) into
    ``alphas`` (k × 4), ψ into ``psis`` and the packed local geometries of object and
    fingertip at the contacts into ``geo_o``, ``geo_f`` (k × 22).  Returns −1, or the
    first finger whose data the reference would reject (it then says why)."""
    d = np.empty((6, 3))
    g = np.empty((3, 4))  # g_of = g_op g_pf (its first three rows)
    for i in range(points.shape[0]):
        for r in range(3):
            for c in range(4):
                g[r, c] = (
                    g_op[r, 0] * g_pf[i, 0, c]
                    + g_op[r, 1] * g_pf[i, 1, c]
                    + g_op[r, 2] * g_pf[i, 2, c]
                    + g_op[r, 3] * g_pf[i, 3, c]
                )
        p0, p1, p2 = points[i, 0], points[i, 1], points[i, 2]
        n0, n1, n2 = normals[i, 0], normals[i, 1], normals[i, 2]
        uo, vo, ok_o = locate(kind_o, params_o, p0, p1, p2, -n0, -n1, -n2)
        # The fingertip's outward normal at the contact is the object's inward normal, in F.
        q0, q1, q2 = p0 - g[0, 3], p1 - g[1, 3], p2 - g[2, 3]
        f0 = q0 * g[0, 0] + q1 * g[1, 0] + q2 * g[2, 0]
        f1 = q0 * g[0, 1] + q1 * g[1, 1] + q2 * g[2, 1]
        f2 = q0 * g[0, 2] + q1 * g[1, 2] + q2 * g[2, 2]
        m0 = n0 * g[0, 0] + n1 * g[1, 0] + n2 * g[2, 0]
        m1 = n0 * g[0, 1] + n1 * g[1, 1] + n2 * g[2, 1]
        m2 = n0 * g[0, 2] + n1 * g[1, 2] + n2 * g[2, 2]
        uf, vf, ok_f = locate(kinds_f[i], params_f[i], f0, f1, f2, m0, m1, m2)
        if not (ok_o and ok_f):
            return i
        chart(kind_o, params_o, uo, vo, d)
        if not local_geometry(d, geo_o[i]):
            return i
        chart(kinds_f[i], params_f[i], uf, vf, d)
        if not local_geometry(d, geo_f[i]):
            return i
        # ψ from the first row of R_loᵀ R_lf: x_loᵀ R_of [x_f y_f].
        x0, x1, x2 = geo_o[i, 3], geo_o[i, 6], geo_o[i, 9]
        r0 = x0 * g[0, 0] + x1 * g[1, 0] + x2 * g[2, 0]
        r1 = x0 * g[0, 1] + x1 * g[1, 1] + x2 * g[2, 1]
        r2 = x0 * g[0, 2] + x1 * g[1, 2] + x2 * g[2, 2]
        a00 = r0 * geo_f[i, 3] + r1 * geo_f[i, 6] + r2 * geo_f[i, 9]
        a01 = r0 * geo_f[i, 4] + r1 * geo_f[i, 7] + r2 * geo_f[i, 10]
        alphas[i, 0], alphas[i, 1], alphas[i, 2], alphas[i, 3] = uf, vf, uo, vo
        psis[i] = math.atan2(-a01, a00)
        for value in (uf, vf, uo, vo, psis[i]):
            if not math.isfinite(value):
                return i
    return -1

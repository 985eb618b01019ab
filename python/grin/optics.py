"""Optics of traced rays: plane crossings, spot diagrams, axis crossings and focal lengths, best
focus, optical path difference against a reference sphere, ray fans.

Thin numpy arithmetic over what grin.trace returns (a grin.Paths): each ray's final state (its
end point, unit direction, index and optical path) continued as a straight line, as a lens-design
program continues rays past the last surface into the image space. So the rays should end in a
homogeneous medium (past the last lens, leaving the box). Everything takes and gives numpy arrays;
spot diagrams also as vtkPolyData (Spot.to_vtk) for ParaView.
"""

from dataclasses import dataclass

import numpy as _np

__all__ = ["plane_crossings", "Spot", "spot", "axis_crossings", "focal_lengths", "best_focus",
           "opd", "ray_fan"]


def _ends(paths):
    e = _np.asarray(paths.end_points, dtype=float)
    d = _np.asarray(paths.end_direction, dtype=float)
    return e, d


def _unit(v, name):
    v = _np.asarray(v, dtype=float).reshape(3)
    n = _np.linalg.norm(v)
    if not n > 0 or not _np.isfinite(n):
        raise ValueError(f"{name} must be a non-zero finite 3-vector, got {v.tolist()}")
    return v / n


def _frame(axis, u=None):
    """Two unit vectors across the unit axis (u given: its part across the axis)."""
    a = axis
    if u is None:
        u = _np.array([1.0, 0, 0]) if abs(a[0]) < 0.9 else _np.array([0, 1.0, 0])
    u = _np.asarray(u, dtype=float) - a * _np.dot(u, a)
    nu = _np.linalg.norm(u)
    if not nu > 0:
        raise ValueError("u must not be parallel to the axis")
    u = u / nu
    return u, _np.cross(a, u)


def plane_crossings(paths, point, normal):
    """Where each ray's final line meets the plane through point with normal: (N, 3), NaN for a
    ray parallel to the plane. The line is continued both ways (a virtual image lies behind)."""
    p0 = _np.asarray(point, dtype=float).reshape(3)
    n = _unit(normal, "normal")
    e, d = _ends(paths)
    dn = d @ n
    with _np.errstate(divide="ignore", invalid="ignore"):
        t = ((p0 - e) @ n) / dn
    t = _np.where(dn != 0, t, _np.nan)
    return e + d * t[:, None]


@dataclass
class Spot:
    """A spot diagram on a plane: the points (N, 3), their coordinates (N, 2) along u and v from
    the centroid, the centroid (3,), the RMS radius about it, the largest radius about it."""
    points: _np.ndarray
    uv: _np.ndarray
    centroid: _np.ndarray
    rms: float
    max_radius: float

    def to_vtk(self):
        """vtkPolyData: one vertex a point, with the arrays U, V and Radius (about the centroid)."""
        from . import vtk as _vtk
        r = _np.hypot(self.uv[:, 0], self.uv[:, 1])
        return _vtk.points_to_polydata(self.points, U=self.uv[:, 0], V=self.uv[:, 1], Radius=r)


def spot(paths, point, normal, u=None):
    """The spot diagram of the rays on the plane through point with normal (rays that miss it,
    NaN, are left out). u: the first direction across the plane (default: any)."""
    n = _unit(normal, "normal")
    x = plane_crossings(paths, point, normal)
    x = x[_np.all(_np.isfinite(x), axis=1)]
    if len(x) == 0:
        raise ValueError("no ray crosses the plane")
    c = x.mean(axis=0)
    uu, vv = _frame(n, u)
    q = x - c
    uv = _np.stack([q @ uu, q @ vv], axis=1)
    r2 = (uv ** 2).sum(axis=1)
    return Spot(points=x, uv=uv, centroid=c, rms=float(_np.sqrt(r2.mean())), max_radius=float(_np.sqrt(r2.max())))


def _along(paths, axis_point, axis):
    """Each final line as a + s b across the axis (a, b: (N, 3) across; s the axial distance
    from axis_point), and the axial coordinate s0 of the end point."""
    o = _np.asarray(axis_point, dtype=float).reshape(3)
    a = _unit(axis, "axis")
    e, d = _ends(paths)
    s0 = (e - o) @ a
    dz = d @ a
    with _np.errstate(divide="ignore", invalid="ignore"):
        b = (d - _np.outer(dz, a)) / dz[:, None]  # transverse change per unit of axial distance
    q0 = (e - o) - _np.outer(s0, a)               # transverse offset at s0
    return q0 - b * s0[:, None], b, s0, a, o


def axis_crossings(paths, axis_point, axis):
    """Where each ray's final line comes closest to the axis (the axis crossing of a meridional
    ray), as the axial distance from axis_point: (N,); NaN for a ray parallel to the axis."""
    q, b, _, _, _ = _along(paths, axis_point, axis)
    bb = (b * b).sum(axis=1)
    with _np.errstate(divide="ignore", invalid="ignore"):
        s = -(q * b).sum(axis=1) / bb
    return _np.where(bb > 0, s, _np.nan)


def focal_lengths(paths, heights, axis, u=(1.0, 0.0, 0.0)):
    """The effective focal length each ray gives, f = -h / tan(u'): h its height at entry (a ray
    entering parallel to the axis), u' the angle its final direction makes with the axis in the
    plane of the axis and h. heights: (N,) signed along u (the direction across the axis the
    heights are measured along), or (N, 3) offsets from the axis. Near-axis rays give the
    paraxial focal length; farther rays show the lens's aberration."""
    a = _unit(axis, "axis")
    _, d = _ends(paths)
    h = _np.asarray(heights, dtype=float)
    if h.ndim == 1:
        uu, _ = _frame(a, _np.asarray(u, dtype=float))
        h = h[:, None] * uu[None, :]
    if h.shape != d.shape:
        raise ValueError(f"heights must be ({len(d)},) or ({len(d)}, 3), got {h.shape}")
    h = h - _np.outer(h @ a, a)
    hn = _np.linalg.norm(h, axis=1)
    with _np.errstate(divide="ignore", invalid="ignore"):
        slope = ((d * h).sum(axis=1) / hn) / (d @ a)  # across the axis, per unit along it, towards h
        return -hn / slope


def best_focus(paths, axis_point, axis):
    """The plane across the axis of least RMS spot radius, and that radius: (s, rms), s the axial
    distance from axis_point. Exact for straight final lines: the spot's spread about its
    centroid is a quadratic in s."""
    q, b, _, _, _ = _along(paths, axis_point, axis)
    ok = _np.all(_np.isfinite(q), axis=1) & _np.all(_np.isfinite(b), axis=1)
    q, b = q[ok], b[ok]
    if len(q) < 2:
        raise ValueError("best_focus needs at least two rays that cross planes across the axis")
    dq, db = q - q.mean(axis=0), b - b.mean(axis=0)
    vb = (db * db).sum(axis=1).mean()
    if not vb > 0:
        raise ValueError("the rays are parallel: no plane of least spread")
    s = -(dq * db).sum(axis=1).mean() / vb
    spread = dq + db * s
    return float(s), float(_np.sqrt((spread * spread).sum(axis=1).mean()))


def opd(paths, image_point, radius, reference=0):
    """Optical path difference of each ray against a reference sphere of the given radius about
    image_point: OPL to where its final line enters the sphere (the path's L plus n times the
    distance, n the index at its end), minus that of ray `reference` (an index, or None for the
    mean). Zero for a perfect image; in lengths (divide by the wavelength for waves). NaN for a
    ray that misses the sphere."""
    c = _np.asarray(image_point, dtype=float).reshape(3)
    if not radius > 0:
        raise ValueError(f"radius must be positive, got {radius}")
    e, d = _ends(paths)
    n = _np.asarray(paths.end_index, dtype=float)
    L = _np.asarray(paths.end_L, dtype=float)
    w = e - c
    bq = (w * d).sum(axis=1)
    disc = bq * bq - ((w * w).sum(axis=1) - radius * radius)
    with _np.errstate(invalid="ignore"):
        t = -bq - _np.sqrt(disc)  # the first meeting along the line: entering the sphere
    opl = _np.where(disc >= 0, L + n * t, _np.nan)
    if reference is None:
        return opl - _np.nanmean(opl)
    return opl - opl[int(reference)]


def ray_fan(paths, heights, point, normal, u):
    """Transverse ray aberration against pupil height: the rays' crossings of the image plane
    along u (the fan's direction across the plane), relative to the crossing of the ray nearest
    the axis (the chief ray of an on-axis fan): (heights, ey), both (N,), sorted by height."""
    h = _np.asarray(heights, dtype=float).reshape(-1)
    x = plane_crossings(paths, point, normal)
    if len(h) != len(x):
        raise ValueError(f"heights has {len(h)} rows for {len(x)} rays")
    uu, _ = _frame(_unit(normal, "normal"), u)
    ey = x @ uu
    ey = ey - ey[int(_np.argmin(_np.abs(h)))]
    order = _np.argsort(h)
    return h[order], ey[order]

"""Ray-deflection tomography: the index field (or density, temperature) that explains measured
exit directions and optical paths of rays (BOS, deflectometry, interferometry), docs/inverse.md.

    medium = grin.reconstruct(views, box, spacing, quantity="density", background=1.2,
                              model="curved", smoothness=1e-3, bounds=(0, None))
    medium.values      # [k, j, i] at box[0] + spacing * (i, j, k), in the quantity
    medium.history     # one dict per iteration: level, iteration, loss, grad_norm, seconds

The unknowns are the grid's values inside the box; the outermost layer of voxels is held at the
background, so that the field meets the surrounding medium without a step and a constant field
deflects nothing. Two forward models share that parametrisation:
  - "curved": every ray is traced through the grid medium (the same tricubic or trilinear kernel
    as grin.trace) and its gradient comes from the adjoint pass of grin.trace_gradient;
  - "straight": rays are straight lines through the grid, the exit direction changes by
    (1/n0) times the integral of the component of grad n across the ray along the line (the first
    order of the ray equation), grad n the exact derivative of the trilinear kernel. It is linear
    in the values: a sparse matrix whose transpose is its exact adjoint.
"""

import contextlib
import math
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from . import AIR_GAS_CONSTANT, AIR_GLADSTONE_DALE

__all__ = ["reconstruct", "Grid", "StraightRayModel", "perpendicular_basis", "check_views"]


def _thread_count(threads):
    import os
    threads = int(threads)
    if threads > 0:
        return threads
    try:
        return max(len(os.sched_getaffinity(0)), 1)
    except AttributeError:
        return max(os.cpu_count() or 1, 1)


@contextlib.contextmanager
def _blas_single_thread():
    """BLAS on one thread while L-BFGS-B runs: its update is a few small dense products per
    iteration, which a threaded OpenBLAS slows down many times over on a busy machine (on 2
    shared cores, 50 iterations on 27 000 unknowns took 5.3 s threaded and 0.21 s on one)."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        yield
        return
    with threadpool_limits(limits=1, user_api="blas"):
        yield


class Grid:
    """The reconstruction grid: dims (nx, ny, nz) points at origin + spacing * (i, j, k)."""

    def __init__(self, origin, spacing, dims):
        self.origin = np.asarray(origin, dtype=np.float64)
        self.spacing = float(spacing)
        self.dims = tuple(int(d) for d in dims)
        if min(self.dims) < 3:
            raise ValueError(f"the grid needs at least 3 points on every axis, got {self.dims}")

    @classmethod
    def from_box(cls, box, spacing):
        box = np.asarray(box, dtype=np.float64)
        ext = box[1] - box[0]
        dims = np.maximum(3, np.round(ext / spacing).astype(int) + 1)
        return cls(box[0], spacing, dims)

    @property
    def shape(self):  # numpy [k, j, i]
        nx, ny, nz = self.dims
        return (nz, ny, nx)

    @property
    def size(self):
        return int(np.prod(self.dims))

    @property
    def upper(self):
        return self.origin + self.spacing * (np.asarray(self.dims) - 1)

    def interior(self):
        """Boolean [k, j, i]: the free voxels (all but the outermost layer)."""
        m = np.zeros(self.shape, dtype=bool)
        m[1:-1, 1:-1, 1:-1] = True
        return m

    def points(self):
        """(nz, ny, nx, 3) world coordinates of the grid points."""
        nx, ny, nz = self.dims
        h, o = self.spacing, self.origin
        z, y, x = np.meshgrid(o[2] + h * np.arange(nz), o[1] + h * np.arange(ny),
                              o[0] + h * np.arange(nx), indexing="ij")
        return np.stack([x, y, z], axis=-1)

    def coarsened(self, factor):
        """The same box with about `factor` times the spacing (the spacing adjusted to fit)."""
        if factor == 1:
            return self
        ext = self.upper - self.origin
        n = max(2, int(round(float(np.max(ext)) / (self.spacing * factor))))
        h = float(np.max(ext)) / n
        dims = np.maximum(3, np.round(ext / h).astype(int) + 1)
        return Grid(self.origin, h, dims)

    def resample(self, values, other):
        """values on this grid, trilinear at the points of grid `other`."""
        from scipy.ndimage import map_coordinates
        p = other.points().reshape(-1, 3)
        u = (p - self.origin) / self.spacing
        out = map_coordinates(values, [u[:, 2], u[:, 1], u[:, 0]], order=1, mode="nearest")
        return out.reshape(other.shape)


def perpendicular_basis(d):
    """Two unit vectors e1, e2 (N, 3) normal to each unit row of d and to each other."""
    d = np.asarray(d, dtype=np.float64)
    a = np.zeros_like(d)
    k = np.argmin(np.abs(d), axis=1)
    a[np.arange(len(d)), k] = 1.0
    e1 = np.cross(d, a)
    e1 /= np.linalg.norm(e1, axis=1)[:, None]
    e2 = np.cross(d, e1)
    return e1, e2


def _clip_to_box(o, d, lo, hi):
    """Entry and exit arc lengths s0 <= s1 of the lines o + s d (s >= 0) in the box [lo, hi]."""
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / d
        t1 = (lo - o) * inv
        t2 = (hi - o) * inv
    tmin = np.where(np.isfinite(t1), np.minimum(t1, t2), -np.inf)
    tmax = np.where(np.isfinite(t1), np.maximum(t1, t2), np.inf)
    # A line parallel to a face: inside the slab or not at all.
    par = ~np.isfinite(t1)
    inside = (o >= lo) & (o <= hi)
    tmin = np.where(par & ~inside, np.inf, tmin)
    s0 = np.maximum(tmin.max(axis=1), 0.0)
    s1 = tmax.min(axis=1)
    miss = ~(np.isfinite(s0) & np.isfinite(s1) & (s1 > s0))
    s0 = np.where(miss, 0.0, s0)
    return s0, np.where(miss, 0.0, s1)


def _summed(sparse, data, rows, cols, shape):
    """CSR of COO entries with duplicates summed, without a sort: COO -> CSR keeps duplicates,
    CSR -> CSC orders each column's entries by row (duplicates side by side), where summing them
    needs no sort, and CSC -> CSR is ordered again."""
    from scipy.sparse import _sparsetools
    M, N = shape
    nnz = len(data)
    indptr = np.empty(M + 1, dtype=np.int32)
    indices = np.empty(nnz, dtype=np.int32)
    vals = np.empty(nnz, dtype=np.float64)
    _sparsetools.coo_tocsr(M, N, nnz, rows.astype(np.int32, copy=False), cols.astype(np.int32, copy=False),
                           np.ascontiguousarray(data, dtype=np.float64), indptr, indices, vals)
    csc = sparse.csr_matrix((vals, indices, indptr), shape=shape).tocsc()
    csc.has_sorted_indices = True
    csc.sum_duplicates()
    return csc.tocsr()


class StraightRayModel:
    """The straight-ray (linear) model of a set of rays on a grid.

    For each ray: two deflection rows, e1 . (d_exit - d) and e2 . (d_exit - d) with e1, e2 normal
    to the ray (perpendicular_basis), and an optical-path row, the integral of n - n0 along the
    line; all linear in dn = n - n0 on the grid's points (the outer layer included; dn = 0 there
    in a reconstruction). The line integrals are midpoint sums over `samples` points per voxel
    length of the part of the line inside the grid, grad n the exact derivative of the trilinear
    kernel at each point.
    """

    # The rows are held in this many blocks whatever the thread count, and A^T r is the sum of
    # the blocks' products in block order: the result is the same for any number of threads.
    BLOCKS = 8

    def __init__(self, grid, origins, directions, n0, samples=0.0, chunk=2048, threads=0):
        from scipy import sparse
        self.grid = grid
        self.o = np.ascontiguousarray(origins, dtype=np.float64)
        d = np.asarray(directions, dtype=np.float64)
        self.d = d / np.linalg.norm(d, axis=1)[:, None]
        self.n0 = float(n0)
        self.samples = float(samples)
        self.e1, self.e2 = perpendicular_basis(self.d)
        self.threads = _thread_count(threads)
        N = len(self.o)

        def chunk_rows(a):
            r, idx, wv, gw = self._stencils(slice(a, min(N, a + chunk)))
            m = min(N, a + chunk) - a
            e1 = self.e1[a + r]
            e2 = self.e2[a + r]
            # rows 2 r (e1), 2 r + 1 (e2); the 8 corners of each sample
            c1 = np.einsum("scx,sx->sc", gw, e1) / self.n0
            c2 = np.einsum("scx,sx->sc", gw, e2) / self.n0
            rows = np.concatenate([np.repeat(2 * r, 8), np.repeat(2 * r + 1, 8)])
            cols = np.concatenate([idx.ravel(), idx.ravel()])
            data = np.concatenate([c1.ravel(), c2.ravel()])
            return (_summed(sparse, data, rows, cols, (2 * m, grid.size)),
                    _summed(sparse, wv.ravel(), np.repeat(r, 8), idx.ravel(), (m, grid.size)))

        # numpy and scipy's sparse kernels release the GIL, so work on threads overlaps; one pool
        # for the model's life, as every iteration applies the matrix and its transpose.
        self._pool = ThreadPoolExecutor(self.threads)
        parts = list(self._pool.map(chunk_rows, range(0, N, chunk)))
        # ray blocks of whole chunks
        bounds = np.linspace(0, len(parts), min(self.BLOCKS, max(len(parts), 1)) + 1).astype(int)
        self._A = [sparse.vstack([p[0] for p in parts[b0:b1]], format="csr")
                   for b0, b1 in zip(bounds[:-1], bounds[1:]) if b1 > b0]
        self._B = [sparse.vstack([p[1] for p in parts[b0:b1]], format="csr")
                   for b0, b1 in zip(bounds[:-1], bounds[1:]) if b1 > b0]
        self._rows = np.cumsum([0] + [b.shape[0] for b in self._B])
        del parts

    @property
    def A(self):
        """The deflection matrix (2N x points) as one CSR matrix."""
        from scipy import sparse
        return sparse.vstack(self._A, format="csr")

    @property
    def B(self):
        """The optical-path matrix (N x points) as one CSR matrix."""
        from scipy import sparse
        return sparse.vstack(self._B, format="csr")

    def _map(self, fn, items):
        if self.threads == 1 or len(items) == 1:
            return [fn(i) for i in items]
        return list(self._pool.map(fn, items))

    def _forward(self, mats, x, width):
        out = np.concatenate(self._map(lambda m: m @ x, mats))
        return out.reshape(-1, width) if width > 1 else out

    def _adjoint(self, mats, r, width):
        r = np.ravel(r)
        parts = self._map(lambda k: mats[k].T @ r[width * self._rows[k]:width * self._rows[k + 1]],
                          list(range(len(mats))))
        out = parts[0].copy()
        for p in parts[1:]:
            out += p
        return out

    def deflection_adjoint(self, r):
        """A^T r for r (N, 2): the gradient of r . deflection(dn) with respect to dn (flat)."""
        return self._adjoint(self._A, r, 2)

    def optical_path_adjoint(self, r):
        """B^T r for r (N,)."""
        return self._adjoint(self._B, r, 1)

    def _samples(self, sl):
        """Quadrature points along the rays of slice sl: (ray index within sl, points (S, 3),
        weights ds (S,)). The part of each line inside the grid is cut at every voxel face it
        crosses; on each piece the trilinear kernel's gradient is a quadratic in the arc length,
        so two Gauss-Legendre points per piece integrate it exactly (samples <= 0), or
        `samples` midpoints per voxel length are used."""
        g = self.grid
        o, d = self.o[sl], self.d[sl]
        s0, s1 = _clip_to_box(o, d, g.origin, g.upper)
        if self.samples > 0:
            L = s1 - s0
            M = np.where(L > 0, np.ceil(L / g.spacing * self.samples).astype(np.int64), 0)
            r = np.repeat(np.arange(len(o)), M)
            first = np.cumsum(M) - M
            j = np.arange(len(r)) - np.repeat(first, M)
            ds = np.where(M > 0, L / np.maximum(M, 1), 0.0)
            s = s0[r] + (j + 0.5) * ds[r]
            return r, o[r] + s[:, None] * d[r], ds[r]
        h = g.spacing
        rays, cuts = [np.arange(len(o)), np.arange(len(o))], [s0, s1]
        for ax in range(3):
            u0 = (o[:, ax] + s0 * d[:, ax] - g.origin[ax]) / h
            u1 = (o[:, ax] + s1 * d[:, ax] - g.origin[ax]) / h
            a, b = np.minimum(u0, u1), np.maximum(u0, u1)
            k0 = np.floor(a).astype(np.int64) + 1
            cnt = np.maximum(np.ceil(b).astype(np.int64) - k0, 0)
            cnt = np.where(np.abs(d[:, ax]) > 1e-300, cnt, 0)
            r = np.repeat(np.arange(len(o)), cnt)
            first = np.cumsum(cnt) - cnt
            k = k0[r] + np.arange(len(r)) - np.repeat(first, cnt)
            sk = (g.origin[ax] + k * h - o[r, ax]) / d[r, ax]
            rays.append(r)
            cuts.append(sk)
        r = np.concatenate(rays)
        sc = np.concatenate(cuts)
        order = np.lexsort((sc, r))
        r, sc = r[order], sc[order]
        same = r[1:] == r[:-1]
        a, b, rr = sc[:-1][same], sc[1:][same], r[:-1][same]
        keep = b - a > 1e-12 * h
        a, b, rr = a[keep], b[keep], rr[keep]
        half, mid = 0.5 * (b - a), 0.5 * (a + b)
        q = half / math.sqrt(3.0)
        s = np.concatenate([mid - q, mid + q])
        r2 = np.concatenate([rr, rr])
        return r2, o[r2] + s[:, None] * d[r2], np.concatenate([half, half])

    def _cells(self, p):
        g = self.grid
        u = (p - g.origin) / g.spacing
        dims = np.asarray(g.dims)
        c = np.clip(np.floor(u).astype(np.int64), 0, dims - 2)
        f = np.clip(u - c, 0.0, 1.0)
        return c, f

    def _stencils(self, sl):
        """Per sample: ray index, the 8 corners' flat indices (S, 8), value weights times ds
        (S, 8) and gradient weights times ds (S, 8, 3)."""
        g = self.grid
        r, p, ds = self._samples(sl)
        c, f = self._cells(p)
        nx, ny, _ = g.dims
        S = len(r)
        idx = np.empty((S, 8), dtype=np.int32)
        wv = np.empty((S, 8))
        gw = np.empty((S, 8, 3))
        h = g.spacing
        for n, (a, b, cc) in enumerate((a, b, cc) for cc in (0, 1) for b in (0, 1) for a in (0, 1)):
            wx = f[:, 0] if a else 1 - f[:, 0]
            wy = f[:, 1] if b else 1 - f[:, 1]
            wz = f[:, 2] if cc else 1 - f[:, 2]
            sx, sy, sz = (2 * a - 1) / h, (2 * b - 1) / h, (2 * cc - 1) / h
            idx[:, n] = ((c[:, 2] + cc) * ny + (c[:, 1] + b)) * nx + (c[:, 0] + a)
            wv[:, n] = wx * wy * wz * ds
            gw[:, n, 0] = sx * wy * wz * ds
            gw[:, n, 1] = wx * sy * wz * ds
            gw[:, n, 2] = wx * wy * sz * ds
        return r, idx, wv, gw

    def deflection(self, dn):
        """(N, 2): the e1, e2 components of d_exit - d for dn on the grid ([k, j, i] or flat)."""
        return self._forward(self._A, np.ravel(dn), 2)

    def optical_path(self, dn):
        """(N,): the integral of dn along each line."""
        return self._forward(self._B, np.ravel(dn), 1)

    def deflection_direct(self, dn, chunk=2048):
        """The same as deflection(), without the matrix: grad n of the trilinear kernel evaluated
        from the 8 corner values at every sample point (a second route, for tests)."""
        g = self.grid
        v = np.ravel(dn)
        nx, ny, _ = g.dims
        h = g.spacing
        out = np.zeros((len(self.o), 2))
        for a0 in range(0, len(self.o), chunk):
            sl = slice(a0, min(len(self.o), a0 + chunk))
            r, p, ds = self._samples(sl)
            c, f = self._cells(p)

            def val(a, b, cc):
                return v[((c[:, 2] + cc) * ny + (c[:, 1] + b)) * nx + (c[:, 0] + a)]

            V = {(a, b, cc): val(a, b, cc) for a in (0, 1) for b in (0, 1) for cc in (0, 1)}
            fx, fy, fz = f[:, 0], f[:, 1], f[:, 2]

            def lerp(x0, x1, t):
                return x0 + t * (x1 - x0)

            # d/dx: the x-difference, bilinear in y, z; likewise for y and z.
            gx = lerp(lerp(V[1, 0, 0] - V[0, 0, 0], V[1, 1, 0] - V[0, 1, 0], fy),
                      lerp(V[1, 0, 1] - V[0, 0, 1], V[1, 1, 1] - V[0, 1, 1], fy), fz) / h
            gy = lerp(lerp(V[0, 1, 0] - V[0, 0, 0], V[1, 1, 0] - V[1, 0, 0], fx),
                      lerp(V[0, 1, 1] - V[0, 0, 1], V[1, 1, 1] - V[1, 0, 1], fx), fz) / h
            gz = lerp(lerp(V[0, 0, 1] - V[0, 0, 0], V[1, 0, 1] - V[1, 0, 0], fx),
                      lerp(V[0, 1, 1] - V[0, 1, 0], V[1, 1, 1] - V[1, 1, 0], fx), fy) / h
            G = np.stack([gx, gy, gz], axis=1) * ds[:, None]
            ri = r + a0
            out[sl, 0] = np.bincount(r, np.einsum("sx,sx->s", G, self.e1[ri]), sl.stop - a0)
            out[sl, 1] = np.bincount(r, np.einsum("sx,sx->s", G, self.e2[ri]), sl.stop - a0)
        return out / self.n0


def _unit(a, what):
    n = np.linalg.norm(a, axis=1)
    if np.any(~(n > 0)):
        raise ValueError(f"{what}[{int(np.argmax(~(n > 0)))}] is not a direction (zero length)")
    return a / n[:, None]


def check_views(views, label="views"):
    """Validated copies of the views: origins, directions (unit), exit_directions (unit),
    optional optical_paths and weights. ValueError names the view and the field."""
    out = []
    if not isinstance(views, (list, tuple)) or not views:
        raise ValueError(f"{label}: must be a non-empty list of views")
    for k, v in enumerate(views):
        where = f"{label}[{k}]"
        if not isinstance(v, dict):
            raise ValueError(f"{where}: must be a dict with origins, directions, exit_directions")
        for key in v:
            if key not in ("origins", "directions", "exit_directions", "optical_paths", "weights",
                           "name"):
                raise ValueError(f"{where}: unknown field {key!r}")
        w = {"name": str(v.get("name", k))}
        for key in ("origins", "directions", "exit_directions"):
            if key not in v:
                raise ValueError(f"{where}: missing field {key!r}")
            a = np.asarray(v[key], dtype=np.float64)
            if a.ndim != 2 or a.shape[1] != 3:
                raise ValueError(f"{where}.{key}: must have shape (N, 3), got {a.shape}")
            if not np.all(np.isfinite(a)):
                raise ValueError(f"{where}.{key}: row {int(np.argwhere(~np.isfinite(a))[0, 0])} "
                                 "is not finite")
            w[key] = a
        N = len(w["origins"])
        if N == 0:
            raise ValueError(f"{where}: has no rays")
        for key in ("directions", "exit_directions"):
            if len(w[key]) != N:
                raise ValueError(f"{where}.{key}: {len(w[key])} rows, origins has {N}")
            w[key] = _unit(w[key], f"{where}.{key}")
        for key in ("optical_paths", "weights"):
            if v.get(key) is not None:
                a = np.asarray(v[key], dtype=np.float64)
                if a.shape != (N,):
                    raise ValueError(f"{where}.{key}: must have shape ({N},), got {a.shape}")
                if not np.all(np.isfinite(a)) or (key == "weights" and np.any(a < 0)):
                    raise ValueError(f"{where}.{key}: must be finite" +
                                     (" and >= 0" if key == "weights" else ""))
                w[key] = a
        out.append(w)
    return out


class _Quantity:
    """n as a function of the reconstructed quantity (gas.h's arithmetic) and its derivative."""

    def __init__(self, quantity, K, pressure, gas_constant):
        if quantity not in ("n", "density", "temperature"):
            raise ValueError(f'quantity must be "n", "density" or "temperature", got {quantity!r}')
        self.q, self.K, self.p, self.R = quantity, float(K), pressure, float(gas_constant)

    def n(self, x):
        if self.q == "n":
            return x
        if self.q == "density":
            return 1.0 + self.K * x
        return 1.0 + self.K * self.p / (self.R * x)

    def dn(self, x):
        if self.q == "n":
            return np.ones_like(x)
        if self.q == "density":
            return np.full_like(x, self.K)
        return -self.K * self.p / (self.R * x * x)


class _LaplacianPreconditioner:
    """y -> z = S y with S = (L / L_max)^(-1/2), L the grid's negative Laplacian on the free
    voxels with the outer layer held (Dirichlet), applied exactly by the type-I sine transform.
    Deflections measure the field's gradient, so the data term's Hessian behaves like L: its
    condition number grows as the square of the points per axis and plain L-BFGS-B needs
    ever more iterations on finer grids; in y it is about flat."""

    def __init__(self, shape):
        self.inner = tuple(s - 2 for s in shape)
        lam = 0.0
        for ax, n in enumerate(self.inner):
            k = np.arange(1, n + 1)
            e = 2 * (1 - np.cos(np.pi * k / (n + 1)))
            sh = [1, 1, 1]
            sh[ax] = n
            lam = lam + e.reshape(sh)
        self.f = np.sqrt(lam.max() / lam)

    def apply(self, y):
        from scipy.fft import dstn, idstn
        u = dstn(y.reshape(self.inner), type=1, norm="ortho")
        return idstn(u * self.f, type=1, norm="ortho").ravel()

    def solve(self, z):
        from scipy.fft import dstn, idstn
        u = dstn(z.reshape(self.inner), type=1, norm="ortho")
        return idstn(u / self.f, type=1, norm="ortho").ravel()


def _regulariser(z, mask, h, ell, smooth, tv, eps):
    """smooth * (h / ell) * sum of squared neighbour differences (about the integral of
    |grad z|^2 over the box, over ell) + tv * (h / ell)^2 * sum of |forward differences| (about
    the integral of |grad z| over ell^2), z the scaled field; value and gradient."""
    val = 0.0
    g = np.zeros_like(z)
    if smooth > 0:
        c = smooth * h / ell
        for ax in range(3):
            dz = np.diff(z, axis=ax)
            val += c * float(np.sum(dz * dz))
            gd = 2 * c * dz
            sl_hi = [slice(None)] * 3
            sl_lo = [slice(None)] * 3
            sl_hi[ax] = slice(1, None)
            sl_lo[ax] = slice(None, -1)
            g[tuple(sl_hi)] += gd
            g[tuple(sl_lo)] -= gd
    if tv > 0:
        c = tv * (h / ell) ** 2
        # forward differences on the common (n-1)^3 block
        dx = z[:-1, :-1, 1:] - z[:-1, :-1, :-1]
        dy = z[:-1, 1:, :-1] - z[:-1, :-1, :-1]
        dzz = z[1:, :-1, :-1] - z[:-1, :-1, :-1]
        mag = np.sqrt(dx * dx + dy * dy + dzz * dzz + eps * eps)
        val += c * float(np.sum(mag))
        gx, gy, gz = c * dx / mag, c * dy / mag, c * dzz / mag
        g[:-1, :-1, 1:] += gx
        g[:-1, 1:, :-1] += gy
        g[1:, :-1, :-1] += gz
        g[:-1, :-1, :-1] -= gx + gy + gz
    g[~mask] = 0.0
    return val, g


def reconstruct(views, box, spacing, *, quantity="density", background=None,
                K=AIR_GLADSTONE_DALE, pressure=101325.0, gas_constant=AIR_GAS_CONSTANT,
                model="curved", smoothness=1e-3, total_variation=0.0, tv_epsilon=1e-3,
                bounds=(None, None), iterations=100, schedule=None, initial=None,
                optical_path_weight=1.0, interpolation="trilinear", step=None, samples=0.0,
                preconditioner="laplacian", bound_penalty=1e3, wavelength=550.0, threads=0,
                progress=None):
    """The field on the grid of `box` ((min xyz), (max xyz)) at `spacing` that best explains the
    views' exit directions (and optical paths), as a grin.Medium (docs/inverse.md).

    views: list of dicts with "origins" (N, 3), "directions" (N, 3), the measured
    "exit_directions" (N, 3), optional "optical_paths" (N,): the optical path difference
    against the background, the integral of n - n0 along the ray (as an interferogram gives it),
    optional "weights" (N,) per ray.
    quantity "n", "density" (n = 1 + K rho) or "temperature" (ideal gas at `pressure`); background:
    the value outside the field and on the box's outer layer of voxels (None: air at 1.2 kg/m^3,
    293.15 K, or n of that air). model: "curved" (grin.trace_gradient) or "straight".
    The loss: sum of squared misfits of the exit directions' components across the ray, over
    the same of the measurements (plus optical_path_weight times the optical paths' relative
    misfit), plus smoothness * R1 + total_variation * TV of the scaled field z = (x - background)
    / scale (scale: n0 times the views' 95th-percentile deflection, in the quantity; see
    _regulariser). bounds: (lower, upper) on the quantity, None for none (density > 0:
    (0, None)). iterations: L-BFGS-B iterations on the finest grid (a list: per level). schedule:
    coarsening factors from coarse to fine, e.g. (4, 2, 1): each level starts from the last
    one's field (None: (1,), the fine grid alone, which with the preconditioner converges
    fastest; docs/inverse.md). preconditioner: "laplacian" (the optimiser works on y with
    z = L^(-1/2) y, see _LaplacianPreconditioner; bounds then act as a penalty of weight
    bound_penalty and the result is clipped to them) or None (L-BFGS-B on z itself, bounds
    exact). progress(info): called each iteration with a dict (level,
    iteration, loss, grad_norm, seconds); an exception it raises stops the run. initial: a
    starting field (values' shape), or "straight" / ("straight", iterations) for the curved
    model: first the straight model's field (its levels and history come first, level -1).
    The returned Medium has .values [k, j, i], .origin, .spacing, .quantity, .history (one dict per
    iteration), .levels.
    """
    with _blas_single_thread():
        return _reconstruct(**locals())


def _reconstruct(views, box, spacing, *, quantity, background, K, pressure, gas_constant, model,
                 smoothness, total_variation, tv_epsilon, bounds, iterations, schedule, initial,
                 optical_path_weight, interpolation, step, samples, preconditioner, bound_penalty,
                 wavelength, threads, progress):
    from scipy.optimize import minimize
    from . import Medium

    views = check_views(views)
    box = np.asarray(box, dtype=np.float64)
    if box.shape != (2, 3) or not np.all(np.isfinite(box)) or np.any(box[1] <= box[0]):
        raise ValueError(f"box must be ((xmin, ymin, zmin), (xmax, ymax, zmax)) with max > min, "
                         f"got {box.tolist()}")
    if np.ndim(spacing) != 0:
        raise ValueError(f"spacing: one number (cubic voxels); a reconstruction grid of box voxels "
                         f"(dx, dy, dz) is not supported, got {tuple(np.ravel(spacing).tolist())}")
    spacing = float(spacing)
    if not spacing > 0:
        raise ValueError(f"spacing must be > 0, got {spacing}")
    if model not in ("curved", "straight"):
        raise ValueError(f'model must be "curved" or "straight", got {model!r}')
    qty = _Quantity(quantity, K, pressure, gas_constant)
    if background is None:
        rho = 1.2
        background = {"density": rho, "temperature": 293.15, "n": 1.0 + K * rho}[quantity]
    background = float(background)
    n0 = float(qty.n(np.float64(background)))
    for name, w in (("smoothness", smoothness), ("total_variation", total_variation)):
        if not (w >= 0 and np.isfinite(w)):
            raise ValueError(f"{name} must be a number >= 0, got {w}")
    lo, hi = bounds
    if lo is not None and hi is not None and not lo < hi:
        raise ValueError(f"bounds: the lower bound {lo} must be below the upper {hi}")
    if lo is not None and not lo <= background or hi is not None and not background <= hi:
        raise ValueError(f"bounds {bounds} must contain the background {background}")

    fine = Grid.from_box(box, spacing)
    if schedule is None:
        schedule = [1]
    schedule = [int(f) for f in schedule]
    if not schedule or schedule[-1] != 1 or any(f < 1 for f in schedule):
        raise ValueError(f"schedule must be coarsening factors ending with 1, got {schedule}")
    if np.isscalar(iterations):
        its = [int(iterations)] * len(schedule)
    else:
        its = [int(i) for i in iterations]
        if len(its) != len(schedule):
            raise ValueError(f"iterations: {len(its)} numbers for {len(schedule)} levels")

    O = np.concatenate([v["origins"] for v in views])
    D = np.concatenate([v["directions"] for v in views])
    E = np.concatenate([v["exit_directions"] for v in views])
    W = np.concatenate([v.get("weights", np.ones(len(v["origins"]))) for v in views])
    e1, e2 = perpendicular_basis(D)
    meas = np.stack([np.einsum("nx,nx->n", E, e1), np.einsum("nx,nx->n", E, e2)], axis=1)
    d_norm = float(np.sum(W[:, None] * meas * meas)) or 1.0
    # The field's scale, from the data: a deviation dn across a feature deflects by about dn / n0,
    # so the views' 95th-percentile deflection times n0 is the index deviation to expect; in the
    # quantity, over dn / d value at the background. z = (x - background) / scale is then of
    # order one whatever the quantity and the flow, and so are the regularisation weights.
    defl = np.hypot(meas[:, 0], meas[:, 1])
    dn_typical = n0 * float(np.percentile(defl, 95)) if len(defl) else 0.0
    dndx = abs(float(qty.dn(np.float64(background))))
    scale = dn_typical / dndx if dn_typical > 0 else (abs(background) if quantity != "n" else 1e-4)
    has_opl = [("optical_paths" in v) for v in views]
    opl_rows = np.concatenate([np.full(len(v["origins"]), "optical_paths" in v) for v in views])
    if any(has_opl):
        P = np.concatenate([v.get("optical_paths", np.zeros(len(v["origins"]))) for v in views])
        p_norm = float(np.sum((W * P * P)[opl_rows])) or 1.0
    # The scene's box holds the grid and every origin; outside the grid n is the background.
    scene_box = np.array([np.minimum(fine.origin, O.min(axis=0)), np.maximum(fine.upper, O.max(axis=0))])
    pad = 1e-6 * float(np.max(scene_box[1] - scene_box[0]))
    scene_box = scene_box + np.array([[-pad] * 3, [pad] * 3])
    ell = float(np.mean(fine.upper - fine.origin))

    history, t_start = [], time.perf_counter()
    straight_start = None
    if isinstance(initial, str) or (isinstance(initial, tuple) and initial and initial[0] == "straight"):
        if model != "curved" or (initial if isinstance(initial, str) else initial[0]) != "straight":
            raise ValueError('initial: "straight" (or ("straight", iterations)) starts the curved model '
                             "from the straight model's field")
        sit = its[-1] if isinstance(initial, str) else int(initial[1])
        straight_start = reconstruct(
            views, box, spacing, quantity=quantity, background=background, K=K, pressure=pressure,
            gas_constant=gas_constant, model="straight", smoothness=smoothness,
            total_variation=total_variation, tv_epsilon=tv_epsilon, bounds=bounds, iterations=sit,
            schedule=[1], optical_path_weight=optical_path_weight, interpolation=interpolation,
            samples=samples, preconditioner=preconditioner, bound_penalty=bound_penalty,
            progress=(None if progress is None else
                      lambda info: progress(dict(info, level=-1, model="straight"))))
        initial = straight_start.values
    x = None if initial is None else np.asarray(initial, dtype=np.float64)
    if x is not None and x.shape != fine.shape:
        raise ValueError(f"initial must have the grid's shape {fine.shape}, got {x.shape}")
    prev_grid = fine if x is not None else None
    levels = []
    for level, (factor, nit) in enumerate(zip(schedule, its)):
        grid = fine.coarsened(factor)
        mask = grid.interior()
        if x is None:
            xg = np.full(grid.shape, background)
        else:
            xg = prev_grid.resample(x, grid)
            xg[~mask] = background
        z0 = (xg - background) / scale
        h = grid.spacing
        t_level = time.perf_counter()

        if model == "straight":
            sm = StraightRayModel(grid, O, D, n0, samples=samples, threads=threads)

            def data_term(xv, sm=sm):
                dn = qty.n(xv) - n0
                dn[~grid.interior()] = 0.0
                res = sm.deflection(dn) - meas
                f = float(np.sum(W[:, None] * res * res)) / d_norm
                gdn = sm.deflection_adjoint(2 * W[:, None] * res / d_norm)
                if any(has_opl):
                    rp = np.where(opl_rows, sm.optical_path(dn) - P, 0.0)
                    f += optical_path_weight * float(np.sum(W * rp * rp)) / p_norm
                    gdn = gdn + sm.optical_path_adjoint(2 * optical_path_weight * W * rp / p_norm)
                return f, gdn.reshape(grid.shape)
        else:
            data_term = _curved_data_term(grid, O, D, W, e1, e2, meas, d_norm, opl_rows,
                                          P if any(has_opl) else None,
                                          p_norm if any(has_opl) else 1.0,
                                          optical_path_weight, qty, quantity, K, pressure,
                                          gas_constant, background, n0, interpolation, step,
                                          scene_box, wavelength, threads)

        last = {}
        zlo = None if lo is None else (lo - background) / scale
        zhi = None if hi is None else (hi - background) / scale
        S = _LaplacianPreconditioner(grid.shape) if preconditioner == "laplacian" else None
        bounded = zlo is not None or zhi is not None

        def to_z(y, grid=grid, mask=mask, S=S):
            z = np.zeros(grid.shape)
            z[mask] = y if S is None else S.apply(y)
            return z

        def fun(y, grid=grid, mask=mask, data_term=data_term, h=h, last=last, S=S, to_z=to_z):
            z = to_z(y)
            xv = background + scale * z
            f, gdn = data_term(xv)
            gz = gdn * qty.dn(xv) * scale
            rv, rg = _regulariser(z, mask, h, ell, smoothness, total_variation, tv_epsilon)
            f = f + rv
            g = (gz + rg)[mask]
            if S is not None and bounded:
                # bounds as a penalty (a linear map of y cannot be boxed by L-BFGS-B)
                zi = z[mask]
                viol = np.zeros_like(zi)
                if zlo is not None:
                    viol += np.minimum(zi - zlo, 0.0)
                if zhi is not None:
                    viol += np.maximum(zi - zhi, 0.0)
                f += bound_penalty * float(np.sum(viol * viol))
                g = g + 2 * bound_penalty * viol
            if S is not None:
                g = S.apply(g)
            last["x"], last["f"], last["g"] = y.copy(), f, g
            return f, g

        nfree = int(mask.sum())
        it_count = [0]

        def callback(yk, level=level, last=last, it_count=it_count, grid=grid, fun=fun, S=S):
            it_count[0] += 1
            if last.get("x") is not None and np.array_equal(last["x"], yk):
                f, g = last["f"], last["g"]
            else:
                f, g = fun(yk)
            # the projected gradient (zero where a bound holds the value)
            pg = g.copy()
            if S is None and zlo is not None:
                pg[(yk <= zlo) & (g > 0)] = 0
            if S is None and zhi is not None:
                pg[(yk >= zhi) & (g < 0)] = 0
            info = {"level": level, "spacing": grid.spacing, "dims": grid.dims,
                    "iteration": it_count[0], "loss": float(f), "grad_norm": float(np.linalg.norm(pg)),
                    "seconds": time.perf_counter() - t_start}
            history.append(info)
            if progress is not None:
                progress(dict(info))

        y0 = z0[mask] if S is None else S.solve(z0[mask])
        f0, g0 = fun(y0)
        history.append({"level": level, "spacing": grid.spacing, "dims": grid.dims,
                        "iteration": 0, "loss": float(f0), "grad_norm": float(np.linalg.norm(g0)),
                        "seconds": time.perf_counter() - t_start})
        if progress is not None:
            progress(dict(history[-1]))
        res = minimize(fun, y0, jac=True, method="L-BFGS-B",
                       bounds=[(zlo, zhi)] * nfree if (S is None and bounded) else None,
                       callback=callback,
                       options={"maxiter": max(nit, 0), "maxcor": 10, "ftol": 1e-14, "gtol": 1e-12,
                                "maxfun": 2 * max(nit, 1) + 20})
        z = to_z(res.x)
        if bounded:
            z[mask] = np.clip(z[mask], zlo, zhi)
        x = background + scale * z
        prev_grid = grid
        levels.append({"level": level, "spacing": grid.spacing, "dims": list(grid.dims),
                       "iterations": int(res.nit), "evaluations": int(res.nfev),
                       "loss": float(res.fun), "message": str(res.message),
                       "seconds": time.perf_counter() - t_level})

    medium = Medium.from_array(x, origin=fine.origin, spacing=fine.spacing, quantity=quantity, K=K,
                               pressure=pressure, gas_constant=gas_constant,
                               interpolation=interpolation, background=n0, tolerance=0.0,
                               edge="background")
    medium.values = x
    medium.origin = tuple(float(a) for a in fine.origin)
    medium.spacing = fine.spacing
    medium.quantity = quantity
    medium.history = history
    medium.levels = levels
    medium.model = model
    medium.scale = scale
    if straight_start is not None:
        for h_ in straight_start.history:
            h_["level"] = -1
        medium.history = straight_start.history + history
        medium.levels = [dict(lv, level=-1, model="straight") for lv in straight_start.levels] + levels
    return medium


def _curved_data_term(grid, O, D, W, e1, e2, meas, d_norm, opl_rows, P, p_norm, opl_weight, qty,
                      quantity, K, pressure, gas_constant, background, n0, interpolation, step,
                      scene_box, wavelength, threads):
    """The data misfit and its gradient with respect to the grid's values through curved rays:
    one grin.trace_gradient call, its misfit computed as each ray ends (one forward pass and
    one reverse sweep).
    Outside the grid n is the background and rays are straight, so each ray starts where its line
    enters the grid's box (the scene's box is that box); a ray that misses it keeps its
    direction and its optical path difference is 0."""
    from . import Medium, Scene, trace_gradient

    h = grid.spacing
    stp = float(step) if step is not None else 0.5 * h
    size = float(np.max(grid.upper - grid.origin))
    pad = 1e-7 * size
    s0, s1 = _clip_to_box(O, D, grid.origin, grid.upper)
    hit = s1 > s0
    Oh = O[hit] + (s0[hit] - 0.5 * pad)[:, None] * D[hit]
    Dh = D[hit]
    box = {"min": (grid.origin - pad).tolist(), "max": (grid.upper + pad).tolist()}
    # The exit plane of each ray for its optical path: normal to its direction, past the grid.
    corners = np.array([[grid.origin[0] if a == 0 else grid.upper[0],
                         grid.origin[1] if b == 0 else grid.upper[1],
                         grid.origin[2] if c == 0 else grid.upper[2]]
                        for a in (0, 1) for b in (0, 1) for c in (0, 1)])
    Zp = np.max(np.einsum("ncx,nx->nc", corners[None, :, :] - Oh[:, None, :], Dh), axis=1) + pad
    # The misfit, ray by ray, computed as each ray ends (grin.trace_gradient's misfit): the end
    # direction's components along e1, e2 against the measured ones, weight W / d_norm; and the
    # optical path difference to the exit plane against P, weight opl_weight W / p_norm.
    w = W / d_norm
    misfit = {"basis": np.stack([e1[hit], e2[hit]], axis=1), "measured": meas[hit], "weights": w[hit]}
    c0 = np.stack([np.einsum("nx,nx->n", D, e1), np.einsum("nx,nx->n", D, e2)], axis=1)
    miss = ~hit
    miss_loss = float(np.sum(w[miss, None] * (c0[miss] - meas[miss]) ** 2))
    if P is not None:
        wl = np.where(opl_rows, opl_weight * W / p_norm, 0.0)
        opd = np.where(opl_rows, P, 0.0)
        misfit.update(opd_weights=wl[hit], opd_plane=Zp, opd=opd[hit], n0=n0)
        miss_loss += float(np.sum((wl * opd * opd)[miss]))

    def term(xv):
        m = Medium.from_array(xv, origin=grid.origin, spacing=h, quantity=quantity, K=K,
                              pressure=pressure, gas_constant=gas_constant,
                              interpolation=interpolation, background=n0, tolerance=0.0,
                               edge="background")
        scene = Scene.from_json({"bounds": box, "medium": "field",
                                 "integrator": {"type": "sharma", "step": stp,
                                                "max_steps": 100000000}},
                                media={"field": m}, seeds_given=True)
        g = trace_gradient(scene, Oh, Dh, medium="field", threads=threads, misfit=misfit)
        bad = ~g.valid | (g.reasons != 1)
        if np.any(bad):
            k = int(np.argmax(bad))
            raise RuntimeError(f"{int(bad.sum())} of {len(bad)} rays did not leave the grid's box "
                               f"(first: ray {int(np.flatnonzero(hit)[k])}, reason {int(g.reasons[k])})")
        # the rays that miss the grid keep their direction and have no optical path difference
        f = g.loss + miss_loss
        # The data term's gradient with respect to n (the caller applies dn / d value).
        return f, np.asarray(g.gradient_n, dtype=np.float64).reshape(grid.shape)

    return term

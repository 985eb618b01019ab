"""Views for grin.reconstruct from background-oriented schlieren (BOS) displacement images.

A BOS set-up as `grin schlieren` describes it (docs/flow-imaging.md): a beam plane (the
camera's pixels: pixel (ix, iy) at center + u x + v y with x = w ((ix + 1/2)/nx - 1/2), y likewise,
v = direction x u, row 0 at -v), the field's mid-plane Z_E / 2 behind it, a background plane Z_B
behind the mid-plane and either a telecentric camera (rays along `direction`) or a pinhole P
Z_C in front of the mid-plane (pixel q looks along q - P). The displacement is what a BOS
evaluation measures: the apparent shift of the background in camera pixels
(`BOSDisplacementPixels`), or on the background plane in scene units (`BOSDisplacement`).

The measured exit direction follows from the thin-object reading of BOS (the deflection takes
place at the mid-plane): the ray of pixel q crosses the mid-plane at X_m, where the undisturbed
ray does, and goes on to the displaced background point B = B0 + displacement, so its exit
direction is (B - X_m) / |B - X_m|. For a field of depth W this misplaces the deflection by up to
W / 2 along the ray: a relative error of the order of W / (2 Z_B) in the deflection, small for
a background far behind the field.
"""

import json
import math
import pathlib

import numpy as np

__all__ = ["bos_view", "bos_view_from_schlieren"]


def _vec(a, what):
    a = np.asarray(a, dtype=np.float64)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{what} must be 3 finite numbers, got {a.tolist()}")
    return a


def bos_view(displacement_x, displacement_y, *, center, direction, u, size, exit_distance,
             background_distance, camera_distance=math.inf, units="pixels", name=None):
    """One view (a dict for grin.reconstruct) from BOS displacement images (ny, nx).

    center, direction, u, size (w, h): the beam plane (the pixels), as in a scene's
    "schlieren"/"beam"; exit_distance Z_E: from the beam plane to the exit plane (the field's
    mid-plane is at Z_E / 2; `grin schlieren`'s summary.json "exit_plane_distance");
    background_distance Z_B: the background behind the mid-plane; camera_distance Z_C: the
    pinhole in front of the mid-plane (inf: telecentric). units: "pixels" (the image shift in
    camera pixels) or "background" (scene units on the background plane). Pixels whose
    displacement is NaN (no ray) are left out. Returns {"origins", "directions",
    "exit_directions", "pixels"} (pixels: the (iy, ix) of each row).
    """
    dx = np.asarray(displacement_x, dtype=np.float64)
    dy = np.asarray(displacement_y, dtype=np.float64)
    if dx.ndim != 2 or dx.shape != dy.shape:
        raise ValueError(f"displacement_x and displacement_y must be images of one shape (ny, nx), "
                         f"got {dx.shape} and {dy.shape}")
    ny, nx = dx.shape
    c = _vec(center, "center")
    d = _vec(direction, "direction")
    if not np.linalg.norm(d) > 0:
        raise ValueError("direction must not be zero")
    d = d / np.linalg.norm(d)
    uu = _vec(u, "u")
    uu = uu - d * (uu @ d)
    if not np.linalg.norm(uu) > 1e-12:
        raise ValueError("u must not be parallel to direction")
    uu /= np.linalg.norm(uu)
    v = np.cross(d, uu)
    w, h = (float(s) for s in size)
    if not (w > 0 and h > 0):
        raise ValueError(f"size must be two numbers > 0, got {list(size)}")
    zE, zB, zC = float(exit_distance), float(background_distance), float(camera_distance)
    if not (zE > 0 and math.isfinite(zE)):
        raise ValueError(f"exit_distance must be > 0, got {zE}")
    if not (zB >= 0.5 * zE and math.isfinite(zB)):
        raise ValueError(f"background_distance ({zB}) must be at least half the exit distance "
                         f"({0.5 * zE}): the background lies behind the field")
    if not (zC > 0.5 * zE):
        raise ValueError(f"camera_distance ({zC}) must be farther than half the exit distance "
                         f"({0.5 * zE}): the camera lies in front of the field")
    if units not in ("pixels", "background"):
        raise ValueError(f'units must be "pixels" or "background", got {units!r}')
    pw, ph = w / nx, h / ny
    iy, ix = np.mgrid[0:ny, 0:nx]
    x = w * ((ix + 0.5) / nx - 0.5)
    y = h * ((iy + 0.5) / ny - 0.5)
    q = c + x[..., None] * uu + y[..., None] * v
    ok = np.isfinite(dx) & np.isfinite(dy)
    q, ddx, ddy = q[ok], dx[ok], dy[ok]
    if math.isinf(zC):
        dirs = np.broadcast_to(d, q.shape).copy()
        to_bg = 1.0
        Xm = q + 0.5 * zE * d
        B0 = q + (0.5 * zE + zB) * d
    else:
        P = c + d * (0.5 * zE - zC)
        dirs = q - P
        dirs /= np.linalg.norm(dirs, axis=1)[:, None]
        to_bg = (zC + zB) / (zC - 0.5 * zE)
        Xm = P + (q - P) * (zC / (zC - 0.5 * zE))
        B0 = P + (q - P) * to_bg
    if units == "pixels":
        sx, sy = ddx * pw * to_bg, ddy * ph * to_bg
    else:
        sx, sy = ddx, ddy
    B = B0 + sx[:, None] * uu + sy[:, None] * v
    e = B - Xm
    e /= np.linalg.norm(e, axis=1)[:, None]
    view = {"origins": q, "directions": dirs, "exit_directions": e,
            "pixels": np.stack([iy[ok], ix[ok]], axis=1)}
    if name is not None:
        view["name"] = str(name)
    return view


def bos_view_from_schlieren(directory, noise=0.0, seed=0):
    """The view of a `grin schlieren` output folder: its summary.json (the geometry) and the
    BOSDisplacementPixels of its flow.vti. noise: the standard deviation of Gaussian noise added
    to the displacements (camera pixels; `seed` seeds it), to try what a real evaluation gives."""
    directory = pathlib.Path(directory)
    sfile = directory / "summary.json"
    try:
        s = json.loads(sfile.read_text(encoding="utf-8"))
        beam, bos = s["beam"], s["bos"]
        geometry = dict(center=beam["center"], direction=beam["direction"], u=beam["u"],
                        size=beam["size"], exit_distance=s["exit_plane_distance"],
                        background_distance=bos["background_distance"],
                        camera_distance=(math.inf if bos["camera"] == "telecentric"
                                         else float(bos["camera"])))
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise ValueError(f"{sfile}: not a grin schlieren summary ({type(e).__name__}: {e})") from None
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkIOXML import vtkXMLImageDataReader
    vfile = directory / "flow.vti"
    if not vfile.is_file():
        raise ValueError(f"{vfile}: no such file")
    reader = vtkXMLImageDataReader()
    reader.SetFileName(str(vfile))
    reader.Update()
    img = reader.GetOutput()
    nx, ny, _ = img.GetDimensions()
    arr = img.GetPointData().GetArray("BOSDisplacementPixels")
    if arr is None:
        raise ValueError(f"{directory / 'flow.vti'}: has no point array BOSDisplacementPixels")
    a = vtk_to_numpy(arr).reshape(ny, nx, -1)
    dx, dy = a[..., 0].astype(np.float64), a[..., 1].astype(np.float64)
    if noise > 0:
        rng = np.random.default_rng(seed)
        dx = dx + rng.normal(0.0, noise, dx.shape)
        dy = dy + rng.normal(0.0, noise, dy.shape)
    return bos_view(dx, dy, units="pixels", name=directory.name, **geometry)

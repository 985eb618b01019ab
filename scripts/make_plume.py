"""Writes a heated-plume density field as a VTK image (.vti) for `grin schlieren`.

A buoyant plume above a small heat source at the origin rises along +y in still air. The model
is the classic self-similar point-source plume (Morton, Taylor and Turner): a Gaussian
temperature excess across the plume whose width grows linearly with height and whose centre-line
excess falls as height^(-5/3), measured from a virtual origin below the source:

    T(r, y) = T_a + dT_0 (h_0 / (y + h_0))^(5/3) exp(-r^2 / b(y)^2),  b(y) = b_0 + alpha y,

r the distance from the axis; density by the ideal-gas law at constant pressure,
rho = p / (R_s T). The grid starts at the source plane y = 0. Lengths in mm.

    .venv/bin/python scripts/make_plume.py out/plume/plume.vti [--voxel 0.5]
"""
import argparse
import pathlib
import sys

import numpy as np
from vtkmodules.util.numpy_support import numpy_to_vtk
from vtkmodules.vtkCommonDataModel import vtkImageData
from vtkmodules.vtkIOXML import vtkXMLImageDataWriter

T_AIR, DT0, P, R_AIR = 293.15, 250.0, 101325.0, 287.05  # K, K, Pa, J/(kg K)
B0, ALPHA, H0 = 2.0, 0.12, 8.0                           # mm, -, mm (virtual origin)
LO, HI = (-20.0, 0.0, -20.0), (20.0, 56.0, 20.0)         # mm


def density(x, y, z):
    yc = np.maximum(y, 0.0)
    b = B0 + ALPHA * yc
    T = T_AIR + DT0 * (H0 / (yc + H0)) ** (5.0 / 3.0) * np.exp(-(x * x + z * z) / (b * b))
    return P / (R_AIR * T)


def density_grid(h=0.5):
    """(rho[k, j, i] at LO + h (i, j, k) in kg/m^3, dims (nx, ny, nz)) on voxels of h mm."""
    dims = [int(round((HI[i] - LO[i]) / h)) + 1 for i in range(3)]
    ax = [LO[i] + h * np.arange(dims[i]) for i in range(3)]
    z, y, x = np.meshgrid(ax[2], ax[1], ax[0], indexing="ij")  # values[k, j, i]
    return density(x, y, z), dims


def plume_image(h=0.5):
    """The plume's density (kg/m^3, point array "density") on voxels of h mm, as vtkImageData."""
    rho, dims = density_grid(h)
    img = vtkImageData()
    img.SetOrigin(*LO)
    img.SetSpacing(h, h, h)
    img.SetDimensions(*dims)
    arr = numpy_to_vtk(np.ascontiguousarray(rho).ravel(), deep=True)
    arr.SetName("density")
    img.GetPointData().AddArray(arr)
    img.GetPointData().SetActiveScalars("density")
    return img


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("output")
    ap.add_argument("--voxel", type=float, default=0.5, help="voxel size (mm)")
    a = ap.parse_args()
    img = plume_image(a.voxel)
    dims, h = img.GetDimensions(), a.voxel
    from vtkmodules.util.numpy_support import vtk_to_numpy
    rho = vtk_to_numpy(img.GetPointData().GetArray("density"))
    out = pathlib.Path(a.output)
    out.parent.mkdir(parents=True, exist_ok=True)
    w = vtkXMLImageDataWriter()
    w.SetFileName(str(out))
    w.SetInputData(img)
    w.SetDataModeToBinary()
    w.SetCompressorTypeToZLib()
    if w.Write() != 1:
        sys.exit(f"make_plume: cannot write {out}")
    print(f"make_plume: wrote {out}: {dims[0]} x {dims[1]} x {dims[2]} points, voxel {h} mm, "
          f"density {rho.min():.4f} .. {rho.max():.4f} kg/m^3")


if __name__ == "__main__":
    main()

"""`grin reconstruct VIEWS.json -o DIR`: ray-deflection tomography from the command line.

The `grin` program runs this module with the Python it was built with (python -m
grin.reconstruct_cli ...). VIEWS.json names the grid, the settings and the views; the arrays
are .npy files (or `grin schlieren` output folders) beside it (docs/inverse.md). DIR receives
field.vti, field.vdb, convergence.png, report.md and report.json, written whole at the end or
not at all.
"""

import argparse
import json
import math
import os
import pathlib
import resource
import shutil
import signal
import subprocess
import sys
import time

import numpy as np

OUTPUTS = ("field.vti", "field.vdb", "convergence.png", "report.md", "report.json")
TOP_KEYS = {"box", "spacing", "quantity", "background", "K", "pressure", "gas_constant", "model",
            "regularisation", "bounds", "iterations", "schedule", "interpolation", "step",
            "wavelength", "views", "truth", "optical_path_weight", "description"}


class InputError(Exception):
    """Bad input: the message names the file and the field."""


def _err(path, pointer, what):
    return InputError(f"{path}: {pointer}: {what}")


def _number(d, key, path, pointer, default=None, positive=False, allow_none=False):
    if key not in d:
        if default is None and not allow_none:
            raise _err(path, f"{pointer}/{key}", "missing required field")
        return default
    v = d[key]
    if v is None and allow_none:
        return None
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise _err(path, f"{pointer}/{key}", f"must be a number, got {json.dumps(v)[:40]}")
    if positive and not v > 0:
        raise _err(path, f"{pointer}/{key}", f"must be > 0, got {v}")
    return float(v)


def _vec3(v, path, pointer):
    if (not isinstance(v, list) or len(v) != 3 or
            not all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v)):
        raise _err(path, pointer, f"must be 3 numbers, got {json.dumps(v)[:60]}")
    return [float(x) for x in v]


def _load_npy(base, name, path, pointer, shape_tail):
    if not isinstance(name, str):
        raise _err(path, pointer, "must be the name of a .npy file beside the JSON")
    f = (base / name)
    try:
        a = np.load(f, allow_pickle=False)
    except (OSError, ValueError) as e:
        raise _err(path, pointer, f"{f}: cannot be read as .npy ({e})") from None
    if not np.issubdtype(a.dtype, np.number):
        raise _err(path, pointer, f"{f}: must hold numbers, has dtype {a.dtype}")
    if a.ndim != len(shape_tail) + 1 or tuple(a.shape[1:]) != shape_tail:
        want = "(N" + "".join(f", {s}" for s in shape_tail) + ")"
        raise _err(path, pointer, f"{f}: must have shape {want}, has {a.shape}")
    if not np.all(np.isfinite(a)):
        raise _err(path, pointer, f"{f}: row {int(np.argwhere(~np.isfinite(a))[0][0])} is not finite")
    return a.astype(np.float64), f


def load_views_file(path):
    """(settings for grin.reconstruct, views, input files, truth array or None)."""
    from .bos import bos_view, bos_view_from_schlieren
    path = pathlib.Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise InputError(f"{path}: cannot be read ({e.__class__.__name__}: {e})") from None

    def no_dupes(pairs):
        d = {}
        for k, v in pairs:
            if k in d:
                raise InputError(f"{path}: key {k!r} given twice in one object")
            d[k] = v
        return d

    try:
        j = json.loads(text, object_pairs_hook=no_dupes)
    except json.JSONDecodeError as e:
        raise InputError(f"{path}: not valid JSON: {e}") from None
    if not isinstance(j, dict):
        raise _err(path, "/", "must be a JSON object")
    for k in j:
        if k not in TOP_KEYS:
            raise _err(path, f"/{k}", f"unknown field (known: {', '.join(sorted(TOP_KEYS))})")
    base = path.parent
    inputs = [path]
    box = j.get("box")
    if not isinstance(box, dict) or set(box) != {"min", "max"}:
        raise _err(path, "/box", 'must be {"min": [x, y, z], "max": [x, y, z]}')
    lo, hi = _vec3(box["min"], path, "/box/min"), _vec3(box["max"], path, "/box/max")
    if not all(b > a for a, b in zip(lo, hi)):
        raise _err(path, "/box", f"max must exceed min on every axis, got {lo} .. {hi}")
    s = {"box": [lo, hi], "spacing": _number(j, "spacing", path, "", positive=True)}
    q = j.get("quantity", "density")
    if q not in ("n", "density", "temperature"):
        raise _err(path, "/quantity", f'must be "n", "density" or "temperature", got {json.dumps(q)[:40]}')
    s["quantity"] = q
    for k, pos in (("background", True), ("K", True), ("pressure", True), ("gas_constant", True),
                   ("step", True), ("wavelength", True), ("optical_path_weight", False)):
        if k in j:
            s[k] = _number(j, k, path, "", positive=pos)
    m = j.get("model", "curved")
    if m not in ("curved", "straight"):
        raise _err(path, "/model", f'must be "curved" or "straight", got {json.dumps(m)[:40]}')
    s["model"] = m
    if "interpolation" in j:
        if j["interpolation"] not in ("trilinear", "tricubic"):
            raise _err(path, "/interpolation", 'must be "trilinear" or "tricubic"')
        s["interpolation"] = j["interpolation"]
    reg = j.get("regularisation", {})
    if not isinstance(reg, dict):
        raise _err(path, "/regularisation", "must be an object")
    for k in reg:
        if k not in ("smoothness", "total_variation", "tv_epsilon"):
            raise _err(path, f"/regularisation/{k}", "unknown field (smoothness, total_variation, tv_epsilon)")
        v = _number(reg, k, path, "/regularisation")
        if v < 0:
            raise _err(path, f"/regularisation/{k}", f"must be >= 0, got {v}")
        s[k] = v
    if "bounds" in j:
        b = j["bounds"]
        if (not isinstance(b, list) or len(b) != 2 or
                not all(x is None or (isinstance(x, (int, float)) and not isinstance(x, bool)) for x in b)):
            raise _err(path, "/bounds", "must be [lower, upper], numbers or null")
        s["bounds"] = tuple(None if x is None else float(x) for x in b)
    if "iterations" in j:
        it = j["iterations"]
        ok = (isinstance(it, int) and not isinstance(it, bool) and it >= 0) or (
            isinstance(it, list) and it and all(isinstance(x, int) and not isinstance(x, bool) and x >= 0 for x in it))
        if not ok:
            raise _err(path, "/iterations", "must be a whole number >= 0 or a list of them (one per level)")
        s["iterations"] = it
    if "schedule" in j:
        sc = j["schedule"]
        if (not isinstance(sc, list) or not sc or sc[-1] != 1 or
                not all(isinstance(x, int) and not isinstance(x, bool) and x >= 1 for x in sc)):
            raise _err(path, "/schedule", "must be a list of whole coarsening factors >= 1 ending with 1, e.g. [4, 2, 1]")
        s["schedule"] = sc
    views_j = j.get("views")
    if not isinstance(views_j, list) or not views_j:
        raise _err(path, "/views", "must be a non-empty list of views")
    views = []
    for k, v in enumerate(views_j):
        ptr = f"/views/{k}"
        if not isinstance(v, dict):
            raise _err(path, ptr, "must be an object")
        name = v.get("name", str(k))
        if "schlieren" in v:
            for key in v:
                if key not in ("schlieren", "noise", "seed", "name"):
                    raise _err(path, f"{ptr}/{key}", "unknown field for a schlieren view (schlieren, noise, seed, name)")
            if not isinstance(v["schlieren"], str):
                raise _err(path, f"{ptr}/schlieren", "must be the name of a grin schlieren output folder")
            folder = base / v["schlieren"]
            noise = _number(v, "noise", path, ptr, default=0.0)
            if noise < 0:
                raise _err(path, f"{ptr}/noise", f"must be >= 0 (camera pixels), got {noise}")
            try:
                view = bos_view_from_schlieren(folder, noise=noise, seed=int(v.get("seed", k)))
            except ValueError as e:
                raise _err(path, f"{ptr}/schlieren", str(e)) from None
            inputs += [folder / "summary.json", folder / "flow.vti"]
        elif "bos" in v:
            b = v["bos"]
            if not isinstance(b, dict):
                raise _err(path, f"{ptr}/bos", "must be an object")
            known = {"displacement", "units", "center", "direction", "u", "size", "exit_distance",
                     "background_distance", "camera_distance"}
            for key in b:
                if key not in known:
                    raise _err(path, f"{ptr}/bos/{key}", f"unknown field (known: {', '.join(sorted(known))})")
            f = base / str(b.get("displacement", ""))
            try:
                disp = np.load(f, allow_pickle=False)
            except (OSError, ValueError) as e:
                raise _err(path, f"{ptr}/bos/displacement", f"{f}: cannot be read as .npy ({e})") from None
            if disp.ndim != 3 or disp.shape[2] != 2:
                raise _err(path, f"{ptr}/bos/displacement", f"{f}: must have shape (ny, nx, 2), has {disp.shape}")
            inputs.append(f)
            try:
                geo = dict(center=_vec3(b.get("center"), path, f"{ptr}/bos/center"),
                           direction=_vec3(b.get("direction"), path, f"{ptr}/bos/direction"),
                           u=_vec3(b.get("u"), path, f"{ptr}/bos/u"),
                           size=b.get("size"),
                           exit_distance=_number(b, "exit_distance", path, f"{ptr}/bos", positive=True),
                           background_distance=_number(b, "background_distance", path, f"{ptr}/bos", positive=True),
                           camera_distance=(math.inf if b.get("camera_distance", "telecentric") == "telecentric"
                                            else _number(b, "camera_distance", path, f"{ptr}/bos", positive=True)),
                           units=b.get("units", "pixels"))
                if (not isinstance(geo["size"], list) or len(geo["size"]) != 2):
                    raise _err(path, f"{ptr}/bos/size", "must be [width, height]")
                view = bos_view(disp[..., 0], disp[..., 1], name=name, **geo)
            except ValueError as e:
                raise _err(path, f"{ptr}/bos", str(e)) from None
        else:
            view = {"name": name}
            for key in v:
                if key not in ("origins", "directions", "exit_directions", "optical_paths", "name"):
                    raise _err(path, f"{ptr}/{key}", "unknown field (origins, directions, exit_directions, "
                               "optical_paths, name; or schlieren; or bos)")
            for key in ("origins", "directions", "exit_directions"):
                if key not in v:
                    raise _err(path, f"{ptr}/{key}", "missing required field")
                view[key], f = _load_npy(base, v[key], path, f"{ptr}/{key}", (3,))
                inputs.append(f)
            if "optical_paths" in v:
                view["optical_paths"], f = _load_npy(base, v["optical_paths"], path, f"{ptr}/optical_paths", ())
                inputs.append(f)
            N = len(view["origins"])
            for key in ("directions", "exit_directions", "optical_paths"):
                if key in view and len(view[key]) != N:
                    raise _err(path, f"{ptr}/{key}", f"has {len(view[key])} rows, origins has {N}")
        view.pop("pixels", None)
        view["name"] = str(name)
        views.append(view)
    truth = None
    if "truth" in j:
        f = base / str(j["truth"])
        try:
            truth = np.load(f, allow_pickle=False).astype(np.float64)
        except (OSError, ValueError) as e:
            raise _err(path, "/truth", f"{f}: cannot be read as .npy ({e})") from None
        inputs.append(f)
    return s, views, inputs, truth


def write_vti(path, values, origin, spacing, quantity, n):
    from vtkmodules.util.numpy_support import numpy_to_vtk
    from vtkmodules.vtkCommonDataModel import vtkImageData
    from vtkmodules.vtkIOXML import vtkXMLImageDataWriter
    img = vtkImageData()
    nz, ny, nx = values.shape
    img.SetDimensions(nx, ny, nz)
    img.SetOrigin(*origin)
    img.SetSpacing(spacing, spacing, spacing)
    for name, a in ((quantity, values), ("n_minus_1", n - 1.0)):
        arr = numpy_to_vtk(np.ascontiguousarray(a, dtype=np.float64).ravel(), deep=True)
        arr.SetName(name)
        img.GetPointData().AddArray(arr)
    img.GetPointData().SetActiveScalars(quantity)
    w = vtkXMLImageDataWriter()
    w.SetFileName(str(path))
    w.SetInputData(img)
    if w.Write() != 1:
        raise OSError(f"{path}: VTK could not write the image")


def write_chart(path, history, title):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    x = np.arange(len(history))
    loss = np.array([h["loss"] for h in history])
    gn = np.array([h["grad_norm"] for h in history])
    fig, ax = plt.subplots(figsize=(7, 4.2), dpi=110)
    ax.semilogy(x, loss, color="C0", label="loss")
    ax.set_xlabel("iteration (all levels, coarse to fine)")
    ax.set_ylabel("loss (misfit / measured, + regularisation; dimensionless)", color="C0")
    ax2 = ax.twinx()
    ax2.semilogy(x, gn, color="C3", label="gradient norm")
    ax2.set_ylabel("projected gradient norm (optimiser variables, dimensionless)", color="C3")
    for i in range(1, len(history)):
        if history[i]["level"] != history[i - 1]["level"]:
            ax.axvline(i, color="0.6", lw=0.8, ls="--")
            ax.text(i, ax.get_ylim()[1], f" {history[i]['dims'][0]}^3", va="top", fontsize=8, color="0.4")
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


class _Progress:
    def __init__(self, total, quiet):
        self.total, self.quiet = max(total, 1), quiet
        self.tty = sys.stderr.isatty()
        self.next_tenth = 1
        self.done = 0

    def __call__(self, info):
        if info["iteration"] > 0:
            self.done += 1
        if self.quiet:
            return
        msg = (f"reconstruct: level {info['level']} ({info['dims'][0]}x{info['dims'][1]}x{info['dims'][2]}) "
               f"iteration {info['iteration']}  loss {info['loss']:.4g}  |grad| {info['grad_norm']:.3g}  "
               f"{info['seconds']:.1f} s")
        if self.tty:
            sys.stderr.write("\r" + msg + "\033[K")
            sys.stderr.flush()
        elif self.done * 10 >= self.next_tenth * self.total or info["iteration"] == 0:
            if info["iteration"] > 0:
                self.next_tenth = self.done * 10 // self.total + 1
            sys.stderr.write(msg + "\n")
            sys.stderr.flush()

    def end(self):
        if self.tty and not self.quiet:
            sys.stderr.write("\n")


def main(argv=None):
    p = argparse.ArgumentParser(prog="grin reconstruct",
                                description="the index (density, temperature) field from ray exit directions "
                                            "(BOS, deflectometry) and optical paths: docs/inverse.md")
    p.add_argument("views", help="VIEWS.json: grid, settings, views (arrays as .npy beside it)")
    p.add_argument("-o", "--output", required=True, help="output folder")
    p.add_argument("--model", choices=("curved", "straight"), help="replaces the JSON's model")
    p.add_argument("--iterations", type=int, help="replaces the JSON's iterations (per level)")
    p.add_argument("--threads", type=int, default=0, help="threads (0: all cores)")
    p.add_argument("--overwrite", action="store_true", help="replace existing output files")
    p.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors")
    a = p.parse_args(argv)
    if a.iterations is not None and a.iterations < 0:
        p.error(f"--iterations: must be >= 0, got {a.iterations}")
    if a.threads < 0:
        p.error(f"--threads: must be >= 0, got {a.threads}")

    out = pathlib.Path(a.output)
    made_dir = False
    partials = []

    def cleanup():
        for f in partials:
            try:
                f.unlink()
            except OSError:
                pass
        if made_dir:
            shutil.rmtree(out, ignore_errors=True)

    def on_signal(sig, frame):
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, on_signal)
    try:
        settings, views, inputs, truth = load_views_file(a.views)
        if a.model:
            settings["model"] = a.model
        if a.iterations is not None:
            settings["iterations"] = a.iterations
        # Outputs checked before any work.
        if out.exists() and not out.is_dir():
            raise InputError(f"{out}: -o must be a folder, and this is a file")
        targets = [out / n for n in OUTPUTS]
        resolved_inputs = {pathlib.Path(os.path.abspath(f)) for f in inputs}
        for t in targets:
            if pathlib.Path(os.path.abspath(t)) in resolved_inputs:
                raise InputError(f"{t}: an output would replace one of the run's inputs")
            if t.is_dir():
                raise InputError(f"{t}: an output is a folder")
            if t.exists() and not a.overwrite:
                raise InputError(f"{t}: exists (give --overwrite to replace it)")
        grin_exe = os.environ.get("GRIN_EXE")
        if not grin_exe or not os.access(grin_exe, os.X_OK):
            raise InputError("GRIN_EXE: the grin program (to write field.vdb with grin convert) is not known; "
                             "run this as `grin reconstruct`")
        if not out.exists():
            out.mkdir(parents=True)
            made_dir = True

        import grin
        its = settings.get("iterations", 100)
        n_levels = len(settings.get("schedule", [1, 1, 1]))
        total = sum(its) if isinstance(its, list) else its * n_levels
        prog = _Progress(total, a.quiet)
        t0 = time.perf_counter()
        kw = {k: v for k, v in settings.items() if k not in ("box", "spacing")}
        medium = grin.reconstruct(views, settings["box"], settings["spacing"], threads=a.threads,
                                  progress=prog, **kw)
        prog.end()
        seconds = time.perf_counter() - t0
        x = medium.values
        nfield = grin.tomography._Quantity(medium.quantity, settings.get("K", grin.AIR_GLADSTONE_DALE),
                                           settings.get("pressure", 101325.0),
                                           settings.get("gas_constant", grin.AIR_GAS_CONSTANT)).n(x)
        n0 = float(nfield[0, 0, 0])

        def part(name):
            stem, ext = os.path.splitext(name)
            f = out / f".~{stem}.partial{ext}"
            partials.append(f)
            return f

        vti = part("field.vti")
        write_vti(vti, x, medium.origin, medium.spacing, medium.quantity, nfield)
        vdb = part("field.vdb")
        r = subprocess.run([grin_exe, "convert", str(vti), "-o", str(vdb), "-K", "1", "--array", "n_minus_1",
                            "--background", repr(n0), "--tolerance", "0", "--overwrite", "-q"],
                           capture_output=True, text=True)
        if r.returncode != 0:
            raise RuntimeError(f"grin convert (field.vdb): {r.stderr.strip()}")
        png = part("convergence.png")
        write_chart(png, medium.history,
                    f"grin reconstruct {pathlib.Path(a.views).name}: {medium.model} rays, "
                    f"{medium.values.shape[2]}x{medium.values.shape[1]}x{medium.values.shape[0]} {medium.quantity}")
        report = {
            "views_file": str(a.views), "model": medium.model, "quantity": medium.quantity,
            "origin": list(medium.origin), "spacing": medium.spacing,
            "dimensions": [int(s) for s in x.shape[::-1]],
            "settings": {k: (list(v) if isinstance(v, tuple) else v) for k, v in settings.items()},
            "views": [{"name": v["name"], "rays": int(len(v["origins"])),
                       "optical_paths": "optical_paths" in v} for v in views],
            "rays": int(sum(len(v["origins"]) for v in views)),
            "levels": medium.levels,
            "final_loss": medium.history[-1]["loss"],
            "final_grad_norm": medium.history[-1]["grad_norm"],
            "seconds": seconds,
            "peak_memory_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
            "value_range": [float(x.min()), float(x.max())],
            "files": {"field.vti": f"point arrays {medium.quantity} and n_minus_1 (n - 1)",
                      "field.vdb": "grid n (stored as n - the background)",
                      "convergence.png": "loss and projected gradient norm by iteration",
                      "report.md": "this report", "report.json": "this report"},
            "history": medium.history,
        }
        if truth is not None:
            if truth.shape != x.shape:
                raise InputError(f"{a.views}: /truth: shape {truth.shape}, the field's is {x.shape}")
            bg = x[0, 0, 0]
            report["relative_l2_error"] = float(np.linalg.norm(x - truth) / np.linalg.norm(truth - bg))
        rj = part("report.json")
        rj.write_text(json.dumps(report, indent=2, default=float) + "\n", encoding="utf-8")
        md = [f"# grin reconstruct: {pathlib.Path(a.views).name}", "",
              f"- model: {medium.model} rays; quantity {medium.quantity}; grid {report['dimensions']} at "
              f"spacing {medium.spacing:g} from {list(medium.origin)}",
              f"- {len(views)} views, {report['rays']} rays; {seconds:.1f} s; peak memory "
              f"{report['peak_memory_mb']:.0f} MB",
              f"- final loss {report['final_loss']:.4g}, projected gradient norm {report['final_grad_norm']:.3g}",
              f"- values {report['value_range'][0]:.6g} .. {report['value_range'][1]:.6g}"]
        if "relative_l2_error" in report:
            md.append(f"- relative L2 error against the truth: {report['relative_l2_error']:.4g}")
        md += ["", "| level | grid | spacing | iterations | evaluations | loss | seconds | stop |",
               "|---|---|---|---|---|---|---|---|"]
        for lv in medium.levels:
            md.append(f"| {lv['level']} | {'x'.join(map(str, lv['dims']))} | {lv['spacing']:.4g} | "
                      f"{lv['iterations']} | {lv['evaluations']} | {lv['loss']:.4g} | {lv['seconds']:.1f} | "
                      f"{lv['message']} |")
        md += ["", "![convergence](convergence.png)", ""]
        rm = part("report.md")
        rm.write_text("\n".join(md), encoding="utf-8")
        for f, name in zip((vti, vdb, png, rm, rj), ("field.vti", "field.vdb", "convergence.png", "report.md",
                                                      "report.json")):
            os.replace(f, out / name)
        partials.clear()
        if not a.quiet:
            print(f"wrote      {out}/{{{', '.join(OUTPUTS)}}}")
            print(f"loss       {report['final_loss']:.4g} after {sum(lv['iterations'] for lv in medium.levels)} "
                  f"iterations, {seconds:.1f} s")
            if "relative_l2_error" in report:
                print(f"rel. L2    {report['relative_l2_error']:.4g}")
        return 0
    except InputError as e:
        cleanup()
        print(f"grin: error: {e}", file=sys.stderr)
        return 1
    except (ValueError, RuntimeError) as e:
        cleanup()
        print(f"grin: error: {a.views}: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        cleanup()
        print("grin: interrupted", file=sys.stderr)
        return 130
    except BaseException:
        cleanup()
        raise


if __name__ == "__main__":
    sys.exit(main())

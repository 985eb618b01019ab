"""Charts of benchmark JSON written by ``grin bench``.

Usage: python -m grin.charts integrators RESULTS.json OUT.png
"""

import json
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

STYLE = {
    "euler": dict(color="#999999", marker="v"),
    "rk4": dict(color="#1f77b4", marker="s"),
    "sharma": dict(color="#d62728", marker="*", markersize=10),
    "symplectic": dict(color="#2ca02c", marker="D"),
    "adaptive": dict(color="#9467bd", marker="o"),
}


def integrators(results, out_png):
    media = results["media"]
    fig, axes = plt.subplots(len(media), 2, figsize=(12, 4.6 * len(media)), squeeze=False)
    for row, (medium, series) in enumerate(media.items()):
        for col, (key, label) in enumerate([("seconds", "time per ray [s]"),
                                            ("evaluations", "evaluations of n and grad n per ray")]):
            ax = axes[row][col]
            for name, runs in series.items():
                pts = [(r[key], r["relative_error"]) for r in runs if r["relative_error"] > 0]
                if not pts:
                    continue
                xs, ys = zip(*sorted(pts))
                tag = name + (" (the paper's method)" if name == "sharma" else "")
                ax.loglog(xs, ys, label=tag, **STYLE.get(name, {}))
            ax.axhline(1e-10, color="k", lw=0.6, ls=":")
            ax.set_xlabel(label)
            ax.set_ylabel("end-point error / path length")
            ax.set_title(f"{medium}: error against {'time' if col == 0 else 'cost'}")
            ax.grid(True, which="both", lw=0.3)
            ax.legend(fontsize=8)
    over = results.get("overhead")
    if over:
        fig.suptitle(f"tracer overhead over bare Sharma arithmetic: {over['ratio']:.2f}x "
                     f"({over['bare_seconds_per_step'] * 1e9:.1f} ns vs "
                     f"{over['tracer_seconds_per_step'] * 1e9:.1f} ns a step)")
    fig.tight_layout()
    fig.savefig(out_png, dpi=110)


def main(argv):
    if len(argv) != 4 or argv[1] not in ("integrators",):
        print(__doc__, file=sys.stderr)
        return 2
    with open(argv[2]) as f:
        results = json.load(f)
    integrators(results, argv[3])
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))

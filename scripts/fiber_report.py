"""The fiber experiment's report (docs/method.md section 6): reads the grin render summaries and the
grin compare figures under out/fiber_experiment/ and writes report.md and report.json there.

Usage: python scripts/fiber_report.py out/fiber_experiment
"""
import json
import pathlib
import sys


def main(argv):
    out = pathlib.Path(argv[1])
    runs = {}
    for d in sorted(p for p in out.iterdir() if (p / "summary.json").exists()):
        s = json.loads((d / "summary.json").read_text())
        r = s["receivers"][0]
        runs[d.name] = {
            "scene": s["scene"], "step": s["step"], "photons": s["photons"],
            "curved_steps": s["curved_steps"], "straight_segments": s["straight_segments"],
            "seconds": s["seconds"]["trace"], "photons_per_second": s["photons_per_second"],
            "received_W": r["power_W"], "emitted_W": s["energy_budget_total"]["emitted_W"],
            "budget_imbalance": s["energy_budget_total"]["relative_imbalance"],
            "relative_noise_of_total": r["relative_noise_of_total"],
        }
    comparisons = [json.loads(p.read_text()) for p in sorted(out.glob("compare_*.json"))]
    report = {"runs": runs, "comparisons": comparisons}
    (out / "report.json").write_text(json.dumps(report, indent=2) + "\n")

    lines = ["# The fiber experiment (docs/method.md section 6), measured", "",
             "Parabolic GRIN fiber n 1.50 on the axis to 1.45 at the core radius 0.5 mm "
             "(g = 0.512076 /mm, pitch 12.270 mm); an LED of radius 0.05 mm at z = 0.1 mm "
             "lighting a 12 degree cone; a receiver one pitch further (z = 12.37 mm), 1 x 1 mm "
             "in 50 x 50 pixels. Each run has its own seed, so two runs of the same physics differ "
             "by photon noise only.", "",
             "| run | step (mm) | photons | curved steps | straight segments | time (s) | photons/s | received / emitted | budget imbalance |",
             "|-----|-----------|---------|--------------|-------------------|----------|-----------|--------------------|------------------|"]
    for name, r in runs.items():
        lines.append(f"| {name} | {r['step']:.4g} | {r['photons']} | {r['curved_steps']} | "
                     f"{r['straight_segments']} | {r['seconds']:.2f} | {r['photons_per_second']:.0f} | "
                     f"{r['received_W'] / r['emitted_W']:.6f} | {r['budget_imbalance']:.1e} |")
    lines += ["", "Agreement of receiver images: relative L2 difference ||a - b|| / ||a|| against "
              "the one photon noise alone gives, sqrt(sum(sigma_a^2 + sigma_b^2)) / ||a||; "
              "chi2/dof of the difference over pixels with light (1 within noise).", "",
              "| a | b | relative L2 | expected from noise | ratio | chi2/dof | verdict |",
              "|---|---|-------------|---------------------|-------|----------|---------|"]
    for c in comparisons:
        ok = c["reduced_chi2"] < 1.3
        lines.append(f"| {c['label_a']} | {c['label_b']} | {c['relative_L2']:.4f} | "
                     f"{c['expected_noise_L2']:.4f} | {c['ratio']:.2f} | {c['reduced_chi2']:.3f} | "
                     f"{'agree within noise' if ok else 'differ beyond noise'} |")
    lines += ["", "Pictures: `compare_*.png` (a, b, |a - b| on one scale), `*/receiver.png`, "
              "`graded_50/paths.png` and `stepped/paths.png` (photon paths; `.vtp` for ParaView).", ""]
    (out / "report.md").write_text("\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))

"""Files of a truth evaluation: truth_summary.json, truth_samples.csv, truth_results.json, the
plot truth_metrics.png (each metric against t_h, a line per model) and a Markdown table.

Input: ``evaluation.truth_run.TruthRunResult.to_dict()``.
"""
from __future__ import annotations

import json
from pathlib import Path

from reachable_space_ros.evaluation.report import _pyplot, write_csv

#: The summary metrics, their labels, and how they are aggregated over the configurations.
SUMMARY_METRICS = (
    ("coverage", "coverage (mean)"),
    ("volume_ratio", "Vol(S)/Vol(CH(truth)) (median)"),
    ("hausdorff_out_mm", "truth outside S [mm] (median)"),
    ("hausdorff_in_mm", "S beyond the truth [mm] (median)"),
)
CSV_COLUMNS = ("config", "horizon", "semantics", "model", "status", "truth_status", "coverage",
               "volume_ratio", "hausdorff_out_mm", "hausdorff_in_mm", "volume", "truth_volume",
               "compute_ms", "n_vertices", "m1", "m2", "m3", "reason", "metrics_reason")


def write_truth_outputs(result: dict, out_dir: Path, plots: bool = True) -> dict[str, Path]:
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    files = {"truth_summary": out_dir / "truth_summary.json",
             "truth_results": out_dir / "truth_results.json",
             "truth_samples": out_dir / "truth_samples.csv",
             "truth_table": out_dir / "truth_table.md"}
    files["truth_summary"].write_text(json.dumps(result["summary"], indent=2) + "\n")
    files["truth_results"].write_text(json.dumps(result, indent=1) + "\n")
    write_csv([{k: r.get(k) for k in CSV_COLUMNS} for r in result["samples"]],
              files["truth_samples"])
    files["truth_table"].write_text(markdown_table(result["summary"]) + "\n")
    if plots:
        files["truth_plot"] = plot_truth(result["summary"], out_dir / "truth_metrics.png")
    return files


def _fmt(value: float | None, key: str) -> str:
    if value is None:
        return "–"
    if key == "coverage":
        return f"{100 * value:.0f}%" if value < 0.995 or value == 1.0 else f"{100 * value:.1f}%"
    if key == "volume_ratio":
        return f"{value:.2f}"
    return f"{value:.0f}" if value >= 10 else f"{value:.1f}"


def markdown_table(summary: dict) -> str:
    """One row per model and t_h: coverage, volume ratio, Hausdorff out/in, time, n."""
    lines = [f"Semantics `{summary['semantics']}`.", "",
             "| model | t_h [s] | coverage | volume ratio | truth outside [mm] | "
             "beyond truth [mm] | ms | n |", "|---|---|---|---|---|---|---|---|"]
    for model, per in summary["models"].items():
        for h, row in per.items():
            ms = row["compute_ms"]
            lines.append(f"| {model} | {float(h):g} | {_fmt(row['coverage'], 'coverage')} | "
                         f"{_fmt(row['volume_ratio'], 'volume_ratio')} | "
                         f"{_fmt(row['hausdorff_out_mm'], 'mm')} | "
                         f"{_fmt(row['hausdorff_in_mm'], 'mm')} | "
                         f"{'–' if ms is None else f'{ms:.2f}'} | {row['n']} |")
    return "\n".join(lines)


def plot_truth(summary: dict, path: Path) -> Path:
    """The four summary metrics against t_h, one line per model."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, 4, figsize=(14, 3.4))
    for ax, (key, label) in zip(axes, SUMMARY_METRICS):
        for model, per in summary["models"].items():
            pts = [(float(h), r[key]) for h, r in per.items() if r[key] is not None]
            if pts:
                xs, ys = zip(*pts)
                ax.plot(xs, ys, marker="o", label=model)
        ax.set_xlabel("t_h [s]")
        ax.set_title(label, fontsize=9)
        if key in ("volume_ratio",) or key.endswith("_mm"):
            ax.set_yscale("symlog", linthresh=1.0)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(f"models against the ground truth, semantics '{summary['semantics']}'",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path

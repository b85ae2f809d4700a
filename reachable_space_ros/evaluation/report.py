"""Tables and plots of an accuracy evaluation (the paper's Fig. 8-10).

Input: the JSON-ready result dictionary of ``evaluation.evaluate.EvaluationResult.to_dict()``
(``samples``: one record per configuration and horizon; ``plane_timings``: one per configuration,
horizon and number of planes). Output: per-horizon summaries (mean, std over the configurations
whose polytope was computed and whose metric is defined), CSV files, PNG plots (matplotlib, Agg
backend, small files) and a Markdown table.
"""
from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Iterable, Optional, Sequence

import numpy as np

SETS = ("polytope", "cube")          # P_x and C_x
METRICS = ("m1", "m2", "m3")
SET_LABELS = {"polytope": "P_x (polytope)", "cube": "C_x (cube)"}
TIMINGS = ("polytope_ms", "cube_ms", "simulation_s")

# The paper's statements about Fig. 10 (section 4.2), per metric, for the docs table.
PAPER_CLAIMS = {
    "m1": "P_x >= 60% at every t_h, falling with t_h; C_x rises with t_h, below P_x",
    "m2": "P_x >= 50% for t_h <= 0.25 s, < 20% for t_h >= 0.5 s, < 10% at 2 s; C_x < 50% always",
    "m3": "P_x ~ 1 for t_h <= 0.25 s, ~ 12 at 2 s; C_x > 50 at 2 s",
}


def _stats(values: Iterable[Optional[float]]) -> tuple[Optional[float], Optional[float], int]:
    """(mean, std, count) of the defined values; (None, None, 0) when none is defined."""
    arr = np.array([v for v in values if v is not None and math.isfinite(v)], dtype=float)
    if arr.size == 0:
        return None, None, 0
    return float(arr.mean()), float(arr.std()), int(arr.size)


def summarize(result: dict) -> list[dict]:
    """One row per horizon: mean/std of m1-m3 for P_x and C_x and of the execution times."""
    horizons = [float(h) for h in result["settings"]["horizons"]]
    rows = []
    for horizon in horizons:
        samples = [s for s in result["samples"] if math.isclose(s["horizon"], horizon)]
        ok = [s for s in samples if s["status"] == "OK"]
        row: dict = {"horizon": horizon, "configs": len(samples), "computed": len(ok)}
        for name in SETS:
            for metric in METRICS:
                mean, std, count = _stats(s[name][metric] for s in ok if s.get(name))
                row[f"{name}_{metric}_mean"], row[f"{name}_{metric}_std"] = mean, std
                row[f"{name}_{metric}_n"] = count
        for key in TIMINGS + ("n_vertices",):
            mean, std, _ = _stats(s[key] for s in ok)
            row[f"{key}_mean"], row[f"{key}_std"] = mean, std
        rows.append(row)
    return rows


def summarize_planes(result: dict) -> list[dict]:
    """One row per number of planes: polytope execution time over all configurations and horizons,
    plus one row per (planes, horizon)."""
    timings = result.get("plane_timings", [])
    counts = sorted({int(t["planes"]) for t in timings})
    horizons = sorted({float(t["horizon"]) for t in timings})
    rows = []
    for count in counts:
        for horizon in [None] + horizons:
            sel = [t for t in timings if t["planes"] == count and t["status"] in ("OK", "EMPTY")
                   and (horizon is None or math.isclose(t["horizon"], horizon))]
            mean, std, n = _stats(t["compute_ms"] for t in sel)
            vmean, _, _ = _stats(t["n_vertices"] for t in sel)
            rows.append({"planes": count, "horizon": "all" if horizon is None else horizon,
                         "samples": n, "compute_ms_mean": mean, "compute_ms_std": std,
                         "n_vertices_mean": vmean})
    return rows


# ---------------------------------------------------------------------------- files
def _csv_value(value):
    return "" if value is None else value


def write_csv(rows: Sequence[dict], path: Path) -> None:
    """Rows of flat dicts as CSV (None as an empty cell)."""
    path = Path(path)
    if not rows:
        path.write_text("")
        return
    fields = list(rows[0].keys())
    with path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=fields)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: _csv_value(row.get(k)) for k in fields})


def sample_rows(result: dict) -> list[dict]:
    """The per-sample records flattened for CSV (one row per configuration and horizon)."""
    rows = []
    for s in result["samples"]:
        row = {k: s[k] for k in ("config", "horizon", "status", "reason", "n_vertices",
                                 "polytope_ms", "cube_ms", "simulation_s")}
        for name in SETS:
            metrics = s.get(name) or {}
            for key in METRICS + ("n_points", "n_inside", "volume", "volume_r1", "volume_r2"):
                row[f"{name}_{key}"] = metrics.get(key)
        rows.append(row)
    return rows


def write_outputs(result: dict, out_dir: Path, plots: bool = True) -> dict[str, Path]:
    """results.json, samples.csv, summary.csv, planes.csv and (optionally) the PNG plots."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    summary, planes = summarize(result), summarize_planes(result)
    full = dict(result, summary=summary, plane_summary=planes)
    files = {"json": out / "results.json", "samples": out / "samples.csv",
             "summary": out / "summary.csv", "planes": out / "planes.csv"}
    files["json"].write_text(json.dumps(full, indent=1, allow_nan=False))
    write_csv(sample_rows(result), files["samples"])
    write_csv(summary, files["summary"])
    write_csv(planes, files["planes"])
    if plots:
        files.update(write_plots(summary, planes, out))
    return files


# ---------------------------------------------------------------------------- plots
def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _series(rows: Sequence[dict], key: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(horizon, mean, std) where the mean is defined."""
    pts = [(r["horizon"], r[f"{key}_mean"], r[f"{key}_std"] or 0.0) for r in rows
           if r.get(f"{key}_mean") is not None]
    if not pts:
        return np.empty(0), np.empty(0), np.empty(0)
    h, m, s = (np.array(v, dtype=float) for v in zip(*pts))
    return h, m, s


def plot_metrics(summary: Sequence[dict], path: Path) -> Path:
    """m1, m2, m3 against t_h for P_x and C_x, mean +- std (Fig. 10)."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(11, 3.4))
    titles = {"m1": "m1 = |X ∩ S| / |X|", "m2": "m2 = Vol(R1) / Vol(S)", "m3": "m3 = Vol(S) / Vol(R2)"}
    for ax, metric in zip(axes, METRICS):
        for name, color in zip(SETS, ("tab:blue", "tab:orange")):
            h, m, s = _series(summary, f"{name}_{metric}")
            if h.size == 0:
                continue
            ax.plot(h, m, "o-", color=color, label=SET_LABELS[name], ms=4)
            lo = np.maximum(m - s, 1e-3) if metric == "m3" else m - s
            ax.fill_between(h, lo, m + s, color=color, alpha=0.2)
        ax.set_title(titles[metric], fontsize=10)
        ax.set_xlabel("horizon t_h [s]")
        ax.grid(alpha=0.3)
        if metric == "m3":
            ax.set_yscale("log")
            ax.axhline(1.0, color="k", lw=0.8, ls="--")
        else:
            ax.set_ylim(-0.02, 1.02)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return Path(path)


def plot_time_horizon(summary: Sequence[dict], path: Path) -> Path:
    """Execution time of P_x (ICHM) and C_x against t_h, mean +- std (Fig. 8), and the simulation."""
    plt = _pyplot()
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(9, 3.2))
    for key, label, color in (("polytope_ms", "P_x (ICHM)", "tab:blue"), ("cube_ms", "C_x", "tab:orange")):
        h, m, s = _series(summary, key)
        if h.size:
            ax.errorbar(h, m, yerr=s, fmt="o-", color=color, label=label, ms=4, capsize=3)
    ax.set_xlabel("horizon t_h [s]")
    ax.set_ylabel("execution time [ms]")
    ax.set_title("set computation", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    h, m, s = _series(summary, "simulation_s")
    if h.size:
        ax2.errorbar(h, m, yerr=s, fmt="o-", color="tab:green", ms=4, capsize=3)
    ax2.set_xlabel("horizon t_h [s]")
    ax2.set_ylabel("simulation time [s]")
    ax2.set_title("nonlinear simulation of all vertex torques", fontsize=10)
    ax2.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return Path(path)


def plot_time_planes(plane_rows: Sequence[dict], path: Path) -> Path:
    """P_x execution time against the number of environment planes (Fig. 9), per horizon."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(5.5, 3.4))
    horizons = sorted({r["horizon"] for r in plane_rows if r["horizon"] != "all"})
    cmap = plt.get_cmap("viridis")
    for i, horizon in enumerate(horizons):
        sel = [r for r in plane_rows if r["horizon"] == horizon and r["compute_ms_mean"] is not None]
        if sel:
            ax.plot([r["planes"] for r in sel], [r["compute_ms_mean"] for r in sel], ".-", lw=0.8,
                    color=cmap(i / max(1, len(horizons) - 1)), label=f"t_h={horizon:g} s")
    sel = [r for r in plane_rows if r["horizon"] == "all" and r["compute_ms_mean"] is not None]
    if sel:
        ax.errorbar([r["planes"] for r in sel], [r["compute_ms_mean"] for r in sel],
                    yerr=[r["compute_ms_std"] for r in sel], fmt="ks-", ms=4, capsize=3, lw=1.5,
                    label="all horizons")
    ax.set_xscale("symlog", linthresh=10)
    ax.set_xlabel("number of environment planes")
    ax.set_ylabel("P_x execution time [ms]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return Path(path)


def write_plots(summary: Sequence[dict], plane_rows: Sequence[dict], out_dir: Path) -> dict[str, Path]:
    out = Path(out_dir)
    files = {"plot_metrics": plot_metrics(summary, out / "metrics.png"),
             "plot_time_horizon": plot_time_horizon(summary, out / "time_horizon.png")}
    if plane_rows:
        files["plot_time_planes"] = plot_time_planes(plane_rows, out / "time_planes.png")
    return files


# ---------------------------------------------------------------------------- markdown
def _fmt(mean: Optional[float], std: Optional[float], pct: bool) -> str:
    if mean is None:
        return "n/a"
    if pct:
        return f"{100 * mean:.0f} ± {100 * (std or 0):.0f}%"
    return f"{mean:.2f} ± {std or 0:.2f}" if mean < 100 else f"{mean:.0f} ± {std or 0:.0f}"


def markdown_table(summary: Sequence[dict]) -> str:
    """Metrics per horizon as a Markdown table (mean ± std over the configurations)."""
    head = ("| t_h [s] | m1 P_x | m1 C_x | m2 P_x | m2 C_x | m3 P_x | m3 C_x | P_x ms | vertices |\n"
            "|---|---|---|---|---|---|---|---|---|")
    lines = [head]
    for r in summary:
        cells = [f"{r['horizon']:g}"]
        for metric in METRICS:
            for name in SETS:
                key = f"{name}_{metric}"
                cells.append(_fmt(r[f"{key}_mean"], r[f"{key}_std"], metric != "m3"))
        cells.append(_fmt(r["polytope_ms_mean"], r["polytope_ms_std"], False))
        cells.append(f"{r['n_vertices_mean']:.0f}" if r["n_vertices_mean"] is not None else "n/a")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)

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
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np

SETS = ("polytope", "cube")          # P_x and C_x
METRICS = ("m1", "m2", "m3")
SET_LABELS = {"polytope": "P_x (polytope)", "cube": "C_x (cube)"}
TIMINGS = ("polytope_ms", "cube_ms", "simulation_s", "metrics_s")

def _stats(values: Iterable[float | None]) -> tuple[float | None, float | None, int]:
    """(mean, std, count) of the defined values; (None, None, 0) when none is defined."""
    arr = np.array([v for v in values if v is not None and math.isfinite(v)], dtype=float)
    if arr.size == 0:
        return None, None, 0
    return float(arr.mean()), float(arr.std()), int(arr.size)


def _median(values: Iterable[float | None]) -> float | None:
    arr = [v for v in values if v is not None and math.isfinite(v)]
    return float(np.median(arr)) if arr else None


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
            mean, std, _ = _stats(s[name]["volume"] for s in ok if s.get(name))
            row[f"{name}_volume_mean"], row[f"{name}_volume_std"] = mean, std
        for key in TIMINGS + ("n_vertices",):
            mean, std, _ = _stats(s[key] for s in ok)
            row[f"{key}_mean"], row[f"{key}_std"] = mean, std
        for key in TIMINGS:  # robust to the odd pre-empted run on a shared machine
            row[f"{key}_median"] = _median(s[key] for s in ok)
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
                         "compute_ms_median": _median(t["compute_ms"] for t in sel),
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
                                 "polytope_ms", "cube_ms", "simulation_s", "metrics_s")}
        for name in SETS:
            metrics = s.get(name) or {}
            for key in METRICS + ("n_points", "n_inside", "volume", "volume_r1", "volume_r2"):
                row[f"{name}_{key}"] = metrics.get(key)
        rows.append(row)
    return rows


def write_outputs(result: dict, out_dir: Path, plots: bool = True) -> dict[str, Path]:
    """results.json, samples.csv, summary.csv, planes.csv, comparison.md (our table and the
    paper's claims checked) and, optionally, the PNG plots."""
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
    files["comparison"] = out / "comparison.md"
    files["comparison"].write_text(
        markdown_table(summary) + "\n\n" + claims_markdown(paper_claims(summary, planes)) + "\n")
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
    titles = {"m1": "m1 = |X ∩ S| / |X|", "m2": "m2 = Vol(R1) / Vol(S)",
              "m3": "m3 = Vol(S) / Vol(R2)  (log axis)"}
    for ax, metric in zip(axes, METRICS):
        for name, color in zip(SETS, ("tab:blue", "tab:orange")):
            h, m, s = _series(summary, f"{name}_{metric}")
            if h.size == 0:
                continue
            ax.plot(h, m, "o-", color=color, label=SET_LABELS[name], ms=4)
            # on the log axis a band below zero cannot be drawn: clip it at a tenth of the mean
            lo = np.maximum(m - s, 0.1 * m) if metric == "m3" else m - s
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
    """Execution times against t_h, mean +- std (dots) and median (crosses): P_x (ICHM) and C_x
    (Fig. 8), and the evaluation's own simulation and metrics."""
    plt = _pyplot()
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(9, 3.2))
    panels = ((ax, (("polytope_ms", "P_x (ICHM)", "tab:blue"), ("cube_ms", "C_x", "tab:orange")),
               "execution time [ms]", "set computation"),
              (ax2, (("simulation_s", "simulation (eq. 18-19)", "tab:green"),
                     ("metrics_s", "metrics m1-m3", "tab:red")),
               "time [s]", "evaluation, all vertex torques"))
    for axis, series, ylabel, title in panels:
        for key, label, color in series:
            h, m, s = _series(summary, key)
            if h.size:
                axis.errorbar(h, m, yerr=s, fmt="o-", color=color, label=label, ms=4, capsize=3)
            med = [(r["horizon"], r[f"{key}_median"]) for r in summary
                   if r.get(f"{key}_median") is not None]
            if med:
                axis.plot(*zip(*med), "x--", color=color, lw=0.8, label=f"{label}, median")
        axis.set_xlabel("horizon t_h [s]")
        axis.set_ylabel(ylabel)
        axis.set_title(title, fontsize=10)
        axis.set_ylim(bottom=0.0)
        axis.grid(alpha=0.3)
        axis.legend(fontsize=7)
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
        sel = [
            r for r in plane_rows if r["horizon"] == horizon and r["compute_ms_mean"] is not None
        ]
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


def write_plots(
    summary: Sequence[dict], plane_rows: Sequence[dict], out_dir: Path
) -> dict[str, Path]:
    out = Path(out_dir)
    files = {"plot_metrics": plot_metrics(summary, out / "metrics.png"),
             "plot_time_horizon": plot_time_horizon(summary, out / "time_horizon.png")}
    if plane_rows:
        files["plot_time_planes"] = plot_time_planes(plane_rows, out / "time_planes.png")
    return files


# ---------------------------------------------------------------------------- markdown
def _fmt(mean: float | None, std: float | None, pct: bool) -> str:
    if mean is None:
        return "n/a"
    if pct:
        return f"{100 * mean:.0f} ± {100 * (std or 0):.0f}%"
    return f"{mean:.2f} ± {std or 0:.2f}" if mean < 100 else f"{mean:.0f} ± {std or 0:.0f}"


def markdown_table(summary: Sequence[dict]) -> str:
    """Metrics per horizon as a Markdown table (mean ± std over the configurations)."""
    head = (
        "| t_h [s] | m1 P_x | m1 C_x | m2 P_x | m2 C_x | m3 P_x | m3 C_x | P_x ms | vertices |\n"
        "|---|---|---|---|---|---|---|---|---|"
    )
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


# ---------------------------------------------------------------------------- the paper's claims
def _mean(summary: Sequence[dict], horizon: float, key: str) -> float | None:
    for r in summary:
        if math.isclose(r["horizon"], horizon):
            return r.get(f"{key}_mean")
    return None


def _claim(text: str, values: dict, test) -> dict | None:
    """A checked claim, or None when the run lacks a value it needs."""
    if not values or any(v is None for v in values.values()):
        return None
    ours = ", ".join(f"{k}: {v:.3g}" for k, v in values.items())
    return {"claim": text, "ours": ours, "holds": bool(test(values))}


def paper_claims(summary: Sequence[dict], plane_rows: Sequence[dict] = ()) -> list[dict]:
    """The paper's statements about Fig. 8-10 (section 4), each checked against this run.

    Only the horizons present in the run are used. "≈ 1" is read as within [0.8, 1.25],
    "≈ 12" as within a factor 1.5 (8..18), "about constant" as max/min of the means < 1.5.
    """
    hs = sorted(r["horizon"] for r in summary)
    short = [h for h in hs if h <= 0.25 + 1e-9]
    long_ = [h for h in hs if h >= 0.5 - 1e-9]
    t2 = [h for h in hs if math.isclose(h, 2.0)]
    m = lambda h, k: _mean(summary, h, k)  # noqa: E731
    fmt = lambda h: f"{h:g}s"  # noqa: E731
    out = [
        _claim("P_x m1 >= 60% at every t_h", {fmt(h): m(h, "polytope_m1") for h in hs},
               lambda v: all(x >= 0.6 for x in v.values())),
        _claim("P_x m1 falls with t_h (last < first)" if len(hs) > 1 else "",
               {fmt(hs[0]): m(hs[0], "polytope_m1"), fmt(hs[-1]): m(hs[-1], "polytope_m1")}
               if len(hs) > 1 else {}, lambda v: list(v.values())[1] < list(v.values())[0]),
        _claim("C_x m1 rises with t_h (last > first)",
               {fmt(hs[0]): m(hs[0], "cube_m1"), fmt(hs[-1]): m(hs[-1], "cube_m1")}
               if len(hs) > 1 else {}, lambda v: list(v.values())[1] > list(v.values())[0]),
        _claim("P_x m2 >= 50% for t_h <= 0.25 s", {fmt(h): m(h, "polytope_m2") for h in short},
               lambda v: all(x >= 0.5 for x in v.values())),
        _claim("P_x m2 < 20% for t_h >= 0.5 s", {fmt(h): m(h, "polytope_m2") for h in long_},
               lambda v: all(x < 0.2 for x in v.values())),
        _claim("m2 < 10% at t_h = 2 s for P_x and C_x",
               {"P_x": m(2.0, "polytope_m2"), "C_x": m(2.0, "cube_m2")} if t2 else {},
               lambda v: all(x < 0.1 for x in v.values())),
        _claim("C_x m2 < 50% at every t_h", {fmt(h): m(h, "cube_m2") for h in hs},
               lambda v: all(x < 0.5 for x in v.values())),
        _claim("P_x m3 ≈ 1 (0.8..1.25) for t_h <= 0.25 s",
               {fmt(h): m(h, "polytope_m3") for h in short},
               lambda v: all(0.8 <= x <= 1.25 for x in v.values())),
        _claim("P_x m3 ≈ 12 (8..18) at t_h = 2 s", {"2s": m(2.0, "polytope_m3")} if t2 else {},
               lambda v: 8.0 <= v["2s"] <= 18.0),
        _claim("C_x m3 > 50 at t_h = 2 s", {"2s": m(2.0, "cube_m3")} if t2 else {},
               lambda v: v["2s"] > 50.0),
    ]
    for metric, better in (("m1", "higher"), ("m2", "higher"), ("m3", "closer to 1")):
        values = {}
        for h in hs:
            p, c = m(h, f"polytope_{metric}"), m(h, f"cube_{metric}")
            if p is None or c is None:
                values[fmt(h)] = None
            elif metric == "m3":
                values[fmt(h)] = abs(math.log(c)) - abs(math.log(p))
            else:
                values[fmt(h)] = p - c
        label = "P_x - C_x" if metric != "m3" else "abs(ln m3 C_x) - abs(ln m3 P_x)"
        out.append(_claim(f"P_x better than C_x on {metric} ({better}) at every t_h; "
                          f"value: {label}", values, lambda v: all(x > 0 for x in v.values())))
    out.append(_claim("mean Vol(P_x) < mean Vol(C_x) at every t_h; value: their ratio",
                      {fmt(r["horizon"]): (r["polytope_volume_mean"] / r["cube_volume_mean"]
                                           if r["polytope_volume_mean"] and r["cube_volume_mean"]
                                           else None) for r in summary},
                      lambda v: all(x < 1 for x in v.values())))
    times = [r.get("polytope_ms_median") for r in summary]
    out.append(_claim("P_x execution time about constant in t_h (medians, max/min < 1.5)",
                      {"max/min": max(times) / min(times)} if times and None not in times else {},
                      lambda v: v["max/min"] < 1.5))
    by_planes = {r["planes"]: r.get("compute_ms_median") for r in plane_rows
                 if r["horizon"] == "all"}
    if 0 in by_planes and 10 in by_planes:
        out.append(_claim("10 planes cost about the same as none (medians, ratio < 1.2)",
                          {"10/0": (by_planes[10] or 0) / by_planes[0] if by_planes[0] else None},
                          lambda v: v["10/0"] < 1.2))
    if 0 in by_planes and 1000 in by_planes:
        out.append(
            _claim(
                "1000 planes more than double the time (medians)",
                {"1000/0": (by_planes[1000] or 0) / by_planes[0] if by_planes[0] else None},
                lambda v: v["1000/0"] > 2.0,
            )
        )
    return [c for c in out if c is not None and c["claim"]]


def claims_markdown(claims: Sequence[dict]) -> str:
    lines = ["| paper (section 4) | this run | holds |", "|---|---|---|"]
    lines += [
        f"| {c['claim']} | {c['ours']} | {'yes' if c['holds'] else '**no**'} |" for c in claims
    ]
    return "\n".join(lines)

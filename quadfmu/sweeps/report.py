"""``quadfmu report TABLE``: a short HTML or Markdown report of a sweep table, with plots.

The report holds: counts and success rate (overall and per value of the first
categorical swept column, e.g. the law), the failure reasons, quantiles of the
metrics, and four figures: the distributions of the errors and of the
settling time; the success rate against each swept parameter (numeric
parameters in equal-width bins); the final error against each swept
parameter; and the trajectories of the worst runs, simulated again in this
process from the SPEC the table records next to it (``TABLE.spec.json``).
The output's suffix picks the format (``.html`` or ``.md``); the PNGs go to a
folder next to it.
"""

from __future__ import annotations

import html
import json
import math
from pathlib import Path

import numpy as np

from ..export import stale_reason
from ..plots.figures import margins_in_inches
from .cases import prepare
from .runner import WarmSystem, simulate_case
from .spec import SpecError, parse_spec
from .statistics import bins, column, group_column, groups_of, levels, rank_worst, swept_columns, table_statistics
from .statistics import numeric as is_numeric
from .statistics import pairs as paired_runs
from .table import read_table, sidecar

__all__ = ["write_report"]

DPI = 80


def _fig():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _plot_errors(rows, groups, path: Path):
    plt = _fig()
    fig, axes = plt.subplots(2, 2, figsize=(9, 6))
    panels = [("rms_position_error", "RMS position error [m]", True),
              ("max_position_error", "max position error [m]", True),
              ("final_position_error", "final position error [m]", True),
              ("settling_time", "settling time [s] (settled runs)", False)]
    for ax, (name, label, log) in zip(axes.flat, panels):
        every = column(rows, name)
        finite = every[np.isfinite(every) & ((every > 0) if log else True)]
        if finite.size == 0:
            ax.text(0.5, 0.5, f"{label}:\nno run has one" if name != "settling_time" else
                    "settling time: no run settled\nto the SPEC's settle_tolerance", ha="center", va="center",
                    transform=ax.transAxes, fontsize="small")
            ax.set_axis_off()
            continue
        lo, hi = float(finite.min()), float(finite.max())
        if log:
            from matplotlib.ticker import NullFormatter

            bins = np.geomspace(lo, hi * 1.0001 if hi > lo else lo * 10, 25)
            ax.set_xscale("log")
            ax.xaxis.set_minor_formatter(NullFormatter())
        else:
            bins = np.linspace(lo, hi if hi > lo else lo + 1.0, 25)
        for label_g, members in groups:
            x = column(members, name)
            x = x[np.isfinite(x) & ((x > 0) if log else True)]
            ax.hist(x, bins=bins, alpha=0.6, label=label_g)
        if name == "settling_time":
            unsettled = int(np.sum(~np.isfinite(every)))
            label = f"{label}; {unsettled} of {len(rows)} never settled"
        ax.set_xlabel(label, fontsize="small")
        ax.set_ylabel("runs", fontsize="small")
        ax.grid(True, alpha=0.3)
    axes.flat[0].legend(fontsize="x-small")
    margins_in_inches(fig, 0.7, 0.2, 0.5, 0.15, wspace=0.22, hspace=0.35)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


def _plot_against(rows, groups, swept, path: Path, what: str):
    """One panel per swept column: success rate (what = 'success') or final error (what = 'final')."""
    plt = _fig()
    from matplotlib.ticker import MaxNLocator

    n = len(swept)
    cols = min(3, n)
    nrows = math.ceil(n / cols)
    fig, axes = plt.subplots(nrows, cols, figsize=(3.6 * cols, 2.9 * nrows), squeeze=False)
    for ax, name in zip(axes.flat, swept):
        values = [r[name] for r in rows]
        numeric = is_numeric(values) and len(set(values)) > 8
        for k, (label, members) in enumerate(groups):
            if what == "success":
                ok = np.array([bool(r["success"]) for r in members], dtype=float)
                if numeric:
                    x = np.array([float(r[name]) for r in members])
                    edges, index = bins(np.array([float(v) for v in values]))
                    index = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, len(edges) - 2)
                    centers = 0.5 * (edges[1:] + edges[:-1])
                    rate = [ok[index == b].mean() if np.any(index == b) else np.nan for b in range(len(centers))]
                    ax.plot(centers, rate, "o-", label=label, color=f"C{k}")
                else:
                    levels = sorted(set(values), key=lambda v: (str(type(v)), v))
                    rate = [ok[[r[name] == v for r in members]].mean() if any(r[name] == v for r in members)
                            else np.nan for v in levels]
                    positions = np.arange(len(levels)) + (k - (len(groups) - 1) / 2) * 0.8 / max(len(groups), 1)
                    ax.bar(positions, rate, width=0.8 / max(len(groups), 1), label=label, color=f"C{k}",
                           edgecolor=f"C{k}", linewidth=1.5)
                    for x_bar, y_bar in zip(positions, rate):  # a 0 % bar has no height: say so
                        if np.isfinite(y_bar):
                            ax.text(x_bar, y_bar + 0.02, f"{100 * y_bar:.0f}%", ha="center", va="bottom",
                                    fontsize=6, color=f"C{k}")
                    ax.set_xticks(np.arange(len(levels)), [f"{v:.3g}" if isinstance(v, float) else str(v)
                                                           for v in levels], fontsize="x-small")
                ax.set_ylim(-0.05, 1.05)
                ax.set_ylabel("success rate", fontsize="small")
            else:
                y = column(members, "final_position_error")
                y = np.where(np.isfinite(y), np.maximum(y, 1e-9), np.nan)
                if numeric or is_numeric(values):
                    x = np.array([float(r[name]) for r in members])
                else:
                    levels = sorted(set(values), key=lambda v: (str(type(v)), v))
                    x = np.array([levels.index(r[name]) for r in members], dtype=float)
                    ax.set_xticks(np.arange(len(levels)), [str(v) for v in levels], fontsize="x-small")
                ok = np.array([bool(r["success"]) for r in members])
                ax.scatter(x[ok], y[ok], s=10, color=f"C{k}", label=label)
                ax.scatter(x[~ok], y[~ok], s=14, color=f"C{k}", marker="x")
                ax.set_yscale("log")
                ax.set_ylabel("final error [m]", fontsize="small")
        ax.set_xlabel(name, fontsize="small")
        ax.tick_params(labelsize="x-small")
        if numeric if what == "success" else is_numeric(values):
            ax.xaxis.set_major_locator(MaxNLocator(5))
        ax.grid(True, alpha=0.3)
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    axes.flat[0].legend(fontsize="x-small")
    if what != "success":
        fig.suptitle("final position error (x: failed run)", fontsize="small")
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


def _plot_heatmap(rows, columns, path: Path):
    """Success rate and median final error over a 2-D grid of two swept columns."""
    plt = _fig()
    a, b = columns
    xs, ys = levels(rows, a), levels(rows, b)
    rate = np.full((len(ys), len(xs)), np.nan)
    final = np.full((len(ys), len(xs)), np.nan)
    for i, y in enumerate(ys):
        for j, x in enumerate(xs):
            members = [r for r in rows if r[a] == x and r[b] == y]
            if members:
                rate[i, j] = np.mean([bool(r["success"]) for r in members])
                errors = column(members, "final_position_error")
                final[i, j] = np.nanmedian(errors) if np.any(np.isfinite(errors)) else np.nan
    fig, axes = plt.subplots(1, 2, figsize=(10, 0.6 * len(ys) + 2.4))
    for ax, values, label, fmt in ((axes[0], rate, "success rate", "{:.0%}"),
                                   (axes[1], final, "median final error [m]", "{:.3g}")):
        image = ax.imshow(values, cmap="RdYlGn" if ax is axes[0] else "viridis_r", aspect="auto",
                          vmin=0 if ax is axes[0] else None, vmax=1 if ax is axes[0] else None)
        ax.set_xticks(range(len(xs)), [f"{v:.3g}" if isinstance(v, float) else str(v) for v in xs], fontsize="x-small")
        ax.set_yticks(range(len(ys)), [f"{v:.3g}" if isinstance(v, float) else str(v) for v in ys], fontsize="x-small")
        ax.set_xlabel(a, fontsize="small")
        ax.set_ylabel(b, fontsize="small")
        ax.set_title(label, fontsize="small")
        for i in range(len(ys)):
            for j in range(len(xs)):
                if np.isfinite(values[i, j]):
                    ax.text(j, i, fmt.format(values[i, j]), ha="center", va="center", fontsize=7)
        fig.colorbar(image, ax=ax, shrink=0.8)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


def _plot_paired(rows, column, swept, path: Path):
    """Final error of one value of ``column`` against the other's, run by run on the same samples."""
    plt = _fig()
    first, second, pairs = paired_runs(rows, column, swept)
    x = np.array([float(a["final_position_error"]) for a, _ in pairs])
    y = np.array([float(b["final_position_error"]) for _, b in pairs])
    x, y = np.maximum(np.nan_to_num(x, nan=1e6), 1e-9), np.maximum(np.nan_to_num(y, nan=1e6), 1e-9)
    ok = np.array([(bool(a["success"]), bool(b["success"])) for a, b in pairs]).reshape(-1, 2)
    fig, ax = plt.subplots(figsize=(5.2, 4.6))
    for (sa, sb), marker, label in (((True, True), "o", "both succeed"), ((True, False), "^", f"only {first}"),
                                    ((False, True), "v", f"only {second}"), ((False, False), "x", "both fail")):
        chosen = (ok[:, 0] == sa) & (ok[:, 1] == sb)
        if np.any(chosen):
            ax.scatter(x[chosen], y[chosen], marker=marker, s=18, label=f"{label} ({int(chosen.sum())})")
    lo, hi = min(x.min(), y.min()), max(x.max(), y.max())
    ax.plot([lo, hi], [lo, hi], "k:", lw=1)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(f"final error [m], {column} = {first}", fontsize="small")
    ax.set_ylabel(f"final error [m], {column} = {second}", fontsize="small")
    ax.set_title(f"{len(pairs)} pairs on the same samples (below the line: {second} better)", fontsize="small")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize="x-small")
    margins_in_inches(fig, 0.95, 0.15, 0.55, 0.35)  # room for minor tick labels (2x10^-4) when the errors span a decade
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


def _plot_worst(traces, path: Path):
    plt = _fig()
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.4))
    for k, (label, columns) in enumerate(traces):
        t = columns["time"]
        e = np.sqrt(sum(columns[f"controller.position_error[{i}]"] ** 2 for i in (1, 2, 3)))
        V = columns["controller.lyapunov"]
        axes[0].semilogy(t, np.maximum(e, 1e-9), color=f"C{k}", label=label)
        if V[0] > 0:
            axes[1].semilogy(t, np.maximum(V / V[0], 1e-16), color=f"C{k}")
        axes[2].plot(columns["plant.position[1]"], columns["plant.position[3]"], color=f"C{k}")
        axes[2].plot(columns["plant.position[1]"][:1], columns["plant.position[3]"][:1], "o", color=f"C{k}", ms=4)
    axes[0].set_ylabel("|position error| [m]", fontsize="small")
    axes[1].set_ylabel("V / V(0)", fontsize="small")
    axes[2].set_xlabel("x [m]", fontsize="small")
    axes[2].set_ylabel("z [m]", fontsize="small")
    axes[2].set_title("path in the x-z plane (o: start)", fontsize="small")
    for ax in axes[:2]:
        ax.set_xlabel("t [s]", fontsize="small")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.tick_params(labelsize="x-small")
    axes[0].legend(fontsize="x-small")
    margins_in_inches(fig, 0.7, 0.15, 0.5, 0.3, wspace=0.3)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


def _resimulate(table: Path, runs, ssp):
    """(label, columns) of each run, simulated again from the SPEC recorded next to the table; or a note why not."""
    meta_path = sidecar(table)
    if not meta_path.exists():
        return [], f"{meta_path.name} is missing: the worst runs cannot be simulated again"
    meta = json.loads(meta_path.read_text())
    ssp_path = Path(ssp) if ssp else (table.parent / meta["ssp"])
    if not ssp_path.exists():
        return [], f"the system {ssp_path} is missing: the worst runs were not simulated again (give --ssp)"
    reason = stale_reason(ssp_path) if ssp_path.is_file() else None
    if reason is not None:
        return [], f"the system {ssp_path} is stale ({reason}): the worst runs were not simulated again"
    spec = parse_spec(meta["spec"], Path(meta.get("spec_path", table)), ssp=ssp_path)
    controller = meta.get("controller") if meta.get("controller") in ("native", "python") else None
    prepared = prepare(spec, ssp_path, controller=controller)
    system = WarmSystem(ssp_path, controller)
    traces = []
    try:
        for row in runs:
            flight = simulate_case(prepared, int(row["run"]), system)
            if flight.rows > 1:
                traces.append((f"run {row['run']}", dict(flight.data)))
    finally:
        system.close()
    return traces, None


def write_report(table, output=None, *, worst: int = 4, ssp=None, group_by=None) -> Path:
    """Write the report; return its path. SpecError (one line) if the table cannot be read.

    ``group_by``: one or two swept columns whose value combinations are compared (default: the
    first swept column with a few values). Two columns also give a heatmap, and a column with two
    values (e.g. two laws) a paired view of the runs on the same samples.
    """
    table = Path(table)
    if not table.exists():
        raise SpecError(f"no table at {table}")
    columns, rows = read_table(table)
    if not rows:
        raise SpecError(f"{table} has no finished run")
    rows.sort(key=lambda r: r["run"])
    out = Path(output) if output else table.with_name(table.stem + "_report.html")
    fmt = out.suffix.lower()
    if fmt not in (".html", ".md"):
        raise SpecError(f"{out}: the report is a .html or .md file")
    figures = out.with_name(out.stem + "_files")
    figures.mkdir(parents=True, exist_ok=True)
    swept = swept_columns(columns)
    if group_by:
        group_by = list(group_by)
        if len(group_by) > 2:
            raise SpecError(f"--group-by takes one or two columns, not {len(group_by)}")
        for name in group_by:
            if name not in swept:
                raise SpecError(f"--group-by {name!r}: not a swept column of {table.name} "
                                f"(swept: {', '.join(swept) or 'none'})")
    else:
        default = group_column(rows, swept)
        group_by = [default] if default else []
    groups = groups_of(rows, group_by)

    images = []
    _plot_errors(rows, groups, figures / "errors.png")
    images.append(("Error distributions", "errors.png"))
    if len(group_by) == 2:
        _plot_heatmap(rows, group_by, figures / "heatmap.png")
        images.append((f"Success and final error over {group_by[0]} and {group_by[1]}", "heatmap.png"))
    paired = next((c for c in group_by if len(levels(rows, c)) == 2), None)
    if paired is not None and paired_runs(rows, paired, swept)[2]:
        _plot_paired(rows, paired, swept, figures / "paired.png")
        images.append((f"The two values of {paired} on the same samples", "paired.png"))
    against = [c for c in swept if c not in group_by]  # the groups' own values are the lines of every panel
    if against:
        _plot_against(rows, groups, against, figures / "success.png", "success")
        images.append(("Success rate against each swept parameter", "success.png"))
        _plot_against(rows, groups, against, figures / "final_error.png", "final")
        images.append(("Final position error against each swept parameter", "final_error.png"))
    ranked = rank_worst(rows)
    note = None
    if worst > 0:
        traces, note = _resimulate(table, ranked[:worst], ssp)
        if traces:
            _plot_worst(traces, figures / "worst.png")
            images.append((f"Trajectories of the {len(traces)} worst runs (simulated again)", "worst.png"))

    stats = table_statistics(rows, swept, groups, ranked[:worst])
    lines_summary = stats.lines + ([note + "."] if note else [])
    reasons = stats.reasons
    stats_header, stats_rows = stats.header, stats.rows
    worst_header, worst_rows = stats.worst_header, stats.worst_rows
    title = f"Sweep report: {table.name}"
    quantile_note = "Metric cells: median / 90th percentile / maximum over the runs (finite values)."
    rel = figures.name

    if fmt == ".md":
        def md_table(header, body):
            return "\n".join(["| " + " | ".join(header) + " |", "|" + " --- |" * len(header)]
                             + ["| " + " | ".join(c.replace("|", "\\|") for c in row) + " |" for row in body])
        parts = [f"# {title}", "", *lines_summary, ""]
        if reasons:
            parts += ["Failures by reason: " + ", ".join(f"{k} ({v})" for k, v in sorted(reasons.items())) + ".", ""]
        parts += ["## Metrics", "", quantile_note, "", md_table(stats_header, stats_rows), ""]
        for caption, name in images:
            parts += [f"## {caption}", "", f"![{caption}]({rel}/{name})", ""]
        if worst_rows:
            parts += [f"## The {len(worst_rows)} worst runs", "", md_table(worst_header, worst_rows), ""]
        out.write_text("\n".join(parts))
    else:
        def html_table(header, body):
            head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
            cells = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in row) + "</tr>" for row in body)
            return f"<table><thead><tr>{head}</tr></thead><tbody>{cells}</tbody></table>"
        parts = ["<!DOCTYPE html>", "<html><head><meta charset='utf-8'>", f"<title>{html.escape(title)}</title>",
                 "<style>body{font-family:sans-serif;max-width:1100px;margin:2em auto}"
                 "table{border-collapse:collapse;font-size:0.85em}td,th{border:1px solid #ccc;padding:2px 6px}"
                 "img{max-width:100%}</style>", "</head><body>", f"<h1>{html.escape(title)}</h1>"]
        parts += [f"<p>{html.escape(line)}</p>" for line in lines_summary]
        if reasons:
            parts.append("<p>Failures by reason: " + html.escape(", ".join(f"{k} ({v})" for k, v in
                                                                         sorted(reasons.items()))) + ".</p>")
        parts += ["<h2>Metrics</h2>", f"<p>{quantile_note}</p>", html_table(stats_header, stats_rows)]
        for caption, name in images:
            parts += [f"<h2>{html.escape(caption)}</h2>", f"<img src='{rel}/{name}' alt='{html.escape(caption)}'>"]
        if worst_rows:
            parts += [f"<h2>The {len(worst_rows)} worst runs</h2>", html_table(worst_header, worst_rows)]
        parts.append("</body></html>")
        out.write_text("\n".join(parts) + "\n")
    return out

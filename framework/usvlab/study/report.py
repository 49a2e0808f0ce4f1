"""Reports of a result store: ``report.html`` (self-contained, figures embedded) and ``report.md``.

Built from the store alone (``results.parquet`` and its journal), so a report can be made while
the batch still runs (of the runs finished so far).  Only the rows that count are read
(:func:`usvlab.study.store.current_results`: superseded and removed rows are history); "policy" below
means a variant label (``pvo``, ``pvo_d30``).  Contents:

* per policy, and per policy and encounter type: runs, failures, collision, safety-violation
  and goal rates with 95 % Wilson score intervals, mean minimum distance, time lost,
  alterations and COLREG score;
* distributions per policy: the empirical CDF of the minimum distance, and of time lost,
  alterations and the COLREG score;
* paired comparisons of every policy with the reference (the batch's first unless
  ``reference`` names another; exactly one run per scenario and seed of each): for continuous
  metrics the mean difference with a 95 % bootstrap interval and the Wilcoxon signed-rank test,
  for collisions and safety violations McNemar's exact test on the discordant pairs
  (``scipy.stats``);
* the outcome (minimum distance, COLREG score) against the primary target's TCPA and DCPA at
  the start (metric ``initial_geometry``), one point per run;
* a grid of the worst runs' trajectories (smallest minimum distance; runs kept with
  ``--keep-runs`` only).
"""

from __future__ import annotations

import base64
import html
import io
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ..contract.storage import atomic_write_text
from ..contract.trajectory import obstacle_column
from .stats import mcnemar, paired_difference, rate
from .store import StoreError, current_results, load_results

#: Continuous metrics compared pairwise: (column, label, larger is better).
PAIRED_METRICS = (
    ("min_distance", "min distance [m]", True),
    ("time_lost", "time lost [s]", False),
    ("extra_path_length", "extra path [m]", False),
    ("course_alterations", "alterations", False),
    ("colreg_score", "COLREG score", True),
    ("effort_yaw", "yaw effort [N m s]", False),
)
#: Binary outcomes compared pairwise (True is bad).
PAIRED_EVENTS = (("collided", "collision"), ("safety_violated", "d_min violated"))


def _rate(frame: pd.DataFrame, col: str) -> str:
    return rate(frame[col]).text() if col in frame and len(frame) else "-"


def _mean(frame: pd.DataFrame, col: str, fmt: str = ".2f") -> str:
    if col not in frame:
        return "-"
    v = pd.to_numeric(frame[col], errors="coerce").dropna()
    return format(float(v.mean()), fmt) if len(v) else "-"


def rates_table(results: pd.DataFrame, by: Sequence[str]) -> pd.DataFrame:
    """Rates with intervals and means, grouped by the columns ``by``."""
    rows = []
    for keys, g in results.groupby(list(by), sort=True, dropna=False, observed=True):
        keys = keys if isinstance(keys, tuple) else (keys,)
        ok = g[g["status"] == "ok"]
        rows.append(
            {
                **dict(zip(by, keys)),
                "runs": len(g),
                "failed": int((g["status"] != "ok").sum()),
                "collision (95 % CI)": _rate(ok, "collided"),
                "d_min violated (95 % CI)": _rate(ok, "safety_violated"),
                "goal reached (95 % CI)": _rate(ok, "reached_goal"),
                "min dist mean [m]": _mean(ok, "min_distance"),
                "time lost mean [s]": _mean(ok, "time_lost", ".1f"),
                "alterations mean": _mean(ok, "course_alterations", ".1f"),
                "COLREG score mean": _mean(ok, "colreg_score", ".3f"),
            }
        )
    return pd.DataFrame(rows)


def _policy_order(root: Path, results: pd.DataFrame) -> list[str]:
    """The batch's policies in the order it was given them (``batch.json``), then any others."""
    import json

    given: list[str] = []
    meta = root / "batch.json"
    if meta.is_file():
        given = [str(p) for p in json.loads(meta.read_text()).get("policies", [])]
    present = set(results["avoidance"].astype(str))
    return [p for p in dict.fromkeys([*given, *sorted(present)]) if p in present]


def _by_run(frame: pd.DataFrame, policy: str) -> pd.DataFrame:
    """The runs of ``policy`` indexed by ``(scenario, seed)``; two runs of one pair are refused."""
    rows = frame[frame["avoidance"] == policy]
    seeds = rows["seed"] if "seed" in rows else pd.Series(0, index=rows.index)
    indexed = rows.set_index([rows["scenario"].astype(str), pd.to_numeric(seeds, errors="coerce").fillna(-1).astype("int64")])
    dup = indexed.index[indexed.index.duplicated()]
    if len(dup):
        n = int(indexed.index.duplicated(keep=False).sum())
        raise StoreError(
            f"paired statistics need one run per scenario and seed of each policy; {policy!r} has "
            f"{n} runs for {len(set(dup))} pair(s), e.g. {dup[0][0]!r} seed {dup[0][1]}"
        )
    return indexed


def paired_table(results: pd.DataFrame, policies: Sequence[str] | None = None, seed: int = 0) -> pd.DataFrame:
    """Every policy against the first of ``policies`` on the runs both finished, paired by scenario and seed.

    Raises
    ------
    StoreError
        If a policy has two runs of one scenario and seed (the pairing would be ambiguous).
    """
    ok = results[results["status"] == "ok"]
    policies = list(policies) if policies is not None else list(dict.fromkeys(results["avoidance"]))
    if len(policies) < 2:
        return pd.DataFrame()
    ref = policies[0]
    base = _by_run(ok, ref)
    rows = []
    for pol in policies[1:]:
        other = _by_run(ok, pol)
        common = base.index.intersection(other.index)
        for col, label, _ in PAIRED_METRICS:
            if col not in ok:
                continue
            a = pd.to_numeric(other.loc[common, col], errors="coerce")
            b = pd.to_numeric(base.loc[common, col], errors="coerce")
            d = paired_difference((a - b).to_numpy(dtype=float), seed=seed)
            if d.n == 0:
                continue
            row: dict[str, Any] = {"comparison": f"{pol} - {ref}", "metric": label, "pairs": d.n}
            row["mean difference"] = f"{d.mean:+.3f}"
            if d.ci is not None:
                row["95 % CI"] = f"[{d.ci[0]:+.3f}, {d.ci[1]:+.3f}]"
                row["test"] = "Wilcoxon signed-rank"
                row["p"] = f"{d.p_wilcoxon:.3g}"
            else:
                row |= {"95 % CI": "-", "test": "-", "p": "-"}
            rows.append(row)
        for col, label in PAIRED_EVENTS:
            if col not in ok:
                continue
            a = other.loc[common, col].astype("boolean")
            b = base.loc[common, col].astype("boolean")
            both = ~(a.isna() | b.isna())
            m = mcnemar(a[both].astype(bool), b[both].astype(bool))
            rows.append(
                {
                    "comparison": f"{pol} - {ref}",
                    "metric": f"{label} rate",
                    "pairs": m.n,
                    "mean difference": f"{m.difference * 100:+.1f} pp",
                    "95 % CI": f"discordant {m.only_a} vs {m.only_b}",
                    "test": "McNemar exact",
                    "p": f"{m.p:.3g}",
                }
            )
    return pd.DataFrame(rows)


def _png(fig: Any) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    return base64.b64encode(buf.getvalue()).decode()


def distribution_figure(results: pd.DataFrame, d_min: float | None) -> Any:
    """Empirical CDFs per policy of minimum distance, time lost, alterations and COLREG score."""
    from matplotlib.figure import Figure

    from ..sim.plotting import COLORS

    ok = results[results["status"] == "ok"]
    panels = [
        ("min_distance", "minimum distance [m]"),
        ("time_lost", "time lost [s]"),
        ("course_alterations", "course alterations"),
        ("colreg_score", "COLREG score"),
    ]
    fig = Figure(figsize=(11, 7.5))
    axes = fig.subplots(2, 2).ravel()
    for ax, (col, label) in zip(axes, panels):
        order = list(results["avoidance"].cat.categories) if hasattr(results["avoidance"], "cat") else []
        for i, pol in enumerate(order or dict.fromkeys(results["avoidance"].astype(str))):
            if col not in ok:
                continue
            v = np.sort(pd.to_numeric(ok.loc[ok["avoidance"] == pol, col], errors="coerce").dropna().to_numpy(dtype=float))
            if len(v):
                ax.step(v, np.arange(1, len(v) + 1) / len(v), where="post", color=COLORS[i % len(COLORS)], label=pol)
        if col == "min_distance" and d_min is not None:
            ax.axvline(d_min, color="k", ls="--", lw=1, label=f"d_min = {d_min:g} m")
        ax.set_xlabel(label)
        ax.set_ylabel("fraction of runs")
        ax.grid(True, alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    return fig


def initial_conditions_figure(results: pd.DataFrame, d_min: float | None) -> Any | None:
    """Outcome against the encounter's initial geometry: minimum distance and COLREG score over the
    primary target's TCPA and DCPA at t = 0 (metric ``initial_geometry``), one colour per policy.

    ``None`` when the table has no initial geometry.
    """
    from matplotlib.figure import Figure

    from ..sim.plotting import COLORS

    ok = results[results["status"] == "ok"]
    if not {"initial_tcpa", "initial_dcpa"} <= set(ok.columns) or ok["initial_tcpa"].isna().all():
        return None
    outcomes = [(c, lb) for c, lb in (("min_distance", "minimum distance [m]"), ("colreg_score", "COLREG score")) if c in ok]
    fig = Figure(figsize=(11, 3.8 * len(outcomes)), layout="constrained")
    axes = np.atleast_2d(fig.subplots(len(outcomes), 2))
    order = list(results["avoidance"].cat.categories) if hasattr(results["avoidance"], "cat") else []
    for row, (col, label) in zip(axes, outcomes):
        for ax, (x, xlabel) in zip(row, (("initial_tcpa", "initial TCPA [s]"), ("initial_dcpa", "initial DCPA [m]"))):
            for i, pol in enumerate(order or dict.fromkeys(ok["avoidance"].astype(str))):
                sel = ok[ok["avoidance"] == pol]
                xs = pd.to_numeric(sel[x], errors="coerce").to_numpy(dtype=float)
                ys = pd.to_numeric(sel[col], errors="coerce").to_numpy(dtype=float)
                ax.scatter(xs, ys, s=10, alpha=0.6, color=COLORS[i % len(COLORS)], label=pol)
            if col == "min_distance" and d_min is not None:
                ax.axhline(d_min, color="k", ls="--", lw=1, label=f"d_min = {d_min:g} m")
            ax.set_xlabel(xlabel)
            ax.set_ylabel(label)
            ax.grid(True, alpha=0.3)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    if handles:
        axes[0, 0].legend(handles, labels, fontsize=7)
    return fig


def worst_runs_figure(results: pd.DataFrame, root: Path, n: int) -> tuple[Any, list[str]] | None:
    """Trajectories of the ``n`` kept runs with the smallest minimum distance (``None`` without kept runs)."""
    from matplotlib.figure import Figure

    ok = results[(results["status"] == "ok") & results["min_distance"].notna()] if "min_distance" in results else results[:0]
    cands = []
    for r in ok.sort_values("min_distance").itertuples():
        folder = root / "runs" / str(r.scenario) / str(r.avoidance)
        if (folder / "trajectory.parquet").is_file():
            try:
                cands.append((r, pd.read_parquet(folder / "trajectory.parquet")))
            except Exception:  # a damaged trajectory (a truncated file) is left out of the figure
                continue
        if len(cands) >= n:
            break
    if not cands:
        return None
    cols = min(3, len(cands))
    rows = math.ceil(len(cands) / cols)
    fig = Figure(figsize=(4.2 * cols, 4.0 * rows), layout="constrained")
    axes = np.atleast_1d(fig.subplots(rows, cols)).ravel()
    names = []
    for ax, (r, df) in zip(axes, cands):
        ax.plot(df["y"], df["x"], color="C0", lw=1.5, label="own ship")
        for name in sorted({c.split(".")[1] for c in df.columns if c.startswith("obs.")}):
            ax.plot(df[obstacle_column(name, "y")], df[obstacle_column(name, "x")], color="C3", lw=1, ls="--")
        nearest = df[[c for c in df.columns if c.endswith(".distance")]].min(axis=1).to_numpy()  # NaN: none present
        if np.isfinite(nearest).any():
            k = int(np.nanargmin(nearest))
            ax.plot(df["y"].iloc[k], df["x"].iloc[k], "ko", ms=4)
        ax.set_title(f"{r.scenario} [{r.avoidance}]\nmin {r.min_distance:.1f} m", fontsize=8)
        ax.set_aspect("equal", adjustable="datalim")
        ax.tick_params(labelsize=7)
        ax.grid(True, alpha=0.3)
        names.append(f"{r.scenario} [{r.avoidance}]")
    for ax in axes[len(cands) :]:
        ax.set_visible(False)
    fig.supxlabel("east [m]", fontsize=9)
    fig.supylabel("north [m]", fontsize=9)
    return fig, names


def _d_min(results: pd.DataFrame) -> float | None:
    if "d_min" in results:
        v = pd.to_numeric(results["d_min"], errors="coerce").dropna()
        if len(v) and v.nunique() == 1:
            return float(v.iloc[0])
    return None


def build_report(
    store: str | Path, out_dir: str | Path | None = None, *, worst: int = 6, reference: str | None = None
) -> tuple[Path, Path]:
    """Write ``report.html`` and ``report.md`` for the store at ``store`` into ``out_dir`` (default: the store).

    Parameters
    ----------
    reference
        The variant label the others are compared with (default: the batch's first).

    Raises
    ------
    StoreError
        If the store cannot be read, holds no run that counts, or ``reference`` is not one of its
        variants.
    """
    # long: the report's sections in reading order, the Markdown and the HTML side by side
    root = Path(store)
    out = Path(out_dir) if out_dir is not None else root
    if worst < 0:
        raise StoreError(f"worst must be 0 or more (got {worst})")
    results = current_results(load_results(root))
    if results.empty:
        raise StoreError(f"{root} holds no run that counts yet (no row, or every row superseded): run the batch first")
    results["kind"] = results["avoidance"]
    results["avoidance"] = results["variant"].astype(str)  # the label names a policy in every table
    if "encounter" not in results:
        results["encounter"] = "all"
    results["encounter"] = results["encounter"].fillna("-").astype(str)
    order = _policy_order(root, results)
    if reference is not None:
        if reference not in order:
            raise StoreError(f"--reference {reference!r} is not a variant of {root}; it holds {', '.join(order)}")
        order = [reference, *[p for p in order if p != reference]]
    results["avoidance"] = pd.Categorical(results["avoidance"], categories=order, ordered=True)
    by_policy = rates_table(results, ["avoidance"])
    # a run with several targets counts once under each encounter type it holds
    by_type = rates_table(
        results.assign(encounter=results["encounter"].str.split("+")).explode("encounter"), ["encounter", "avoidance"]
    )
    paired = paired_table(results.assign(avoidance=results["avoidance"].astype(str)), order)
    failed = results[results["status"] != "ok"][["scenario", "avoidance", "error"]]
    n_scen = results["scenario"].nunique()
    title = f"usvlab report: {root.name}"
    intro = (
        f"{len(results)} run(s) of {n_scen} scenario(s) with {results['avoidance'].nunique()} policy(ies); "
        f"{int((results['status'] != 'ok').sum())} failed. Rates with 95 % Wilson score intervals."
    )

    def md_table(df: pd.DataFrame) -> str:
        return str(df.to_markdown(index=False)) if len(df) else "(none)"

    md = [f"# {title}", "", intro, "", "## By policy", "", md_table(by_policy), "", "## By policy and encounter type", ""]
    md += [md_table(by_type), "", f"## Paired comparisons against `{order[0]}`", "", md_table(paired)]
    md += ["", "## Failed runs", "", md_table(failed), "", "Figures: see report.html.", ""]

    figs = [("Distributions per policy", _png(distribution_figure(results, _d_min(results))), "")]
    initial = initial_conditions_figure(results, _d_min(results))
    if initial is not None:
        figs.append(("Outcome against the initial geometry (primary target at t = 0)", _png(initial), ""))
    worst_fig = worst_runs_figure(results, root, worst)
    if worst_fig is not None:
        figs.append((f"The {len(worst_fig[1])} worst runs (smallest minimum distance)", _png(worst_fig[0]), ""))
    else:
        figs.append(("The worst runs", "", "No run is kept in this store: trajectories need 'usvlab batch --keep-runs'."))

    def h(df: pd.DataFrame) -> str:
        return df.to_html(index=False, border=0, classes="t", na_rep="-") if len(df) else "<p>(none)</p>"

    body = [f"<h1>{html.escape(title)}</h1>", f"<p>{html.escape(intro)}</p>"]
    body += ["<h2>By policy</h2>", h(by_policy), "<h2>By policy and encounter type</h2>", h(by_type)]
    body += [f"<h2>Paired comparisons against {html.escape(order[0])}</h2>", h(paired)]
    for caption, data, note in figs:
        body.append(f"<h2>{html.escape(caption)}</h2>")
        body.append(
            f'<img alt="{html.escape(caption)}" src="data:image/png;base64,{data}">' if data else f"<p>{html.escape(note)}</p>"
        )
    body += ["<h2>Failed runs</h2>", h(failed)]
    style = (
        "body{font-family:sans-serif;max-width:1200px;margin:2em auto;color:#222}"
        "table.t{border-collapse:collapse;font-size:13px;margin:1em 0}"
        "table.t td,table.t th{border-bottom:1px solid #ddd;padding:3px 8px;text-align:left}img{max-width:100%}"
    )
    page = f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title><style>{style}</style></head>"
    page += "<body>" + "\n".join(body) + "</body></html>\n"
    html_path = atomic_write_text(out / "report.html", page)
    md_path = atomic_write_text(out / "report.md", "\n".join(md))
    return html_path, md_path

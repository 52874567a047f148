"""``exokit report RESULTS``: a study's statistics and figures, as one self-contained HTML
file (every figure embedded as a base64 PNG), PNG and SVG files and a Markdown summary.

Figures: the design (each subject's order of conditions), per-subject paired plots of every
contrast (one line per subject: the unit of the statistics) and learning curves (the
study's ``curve`` measure over trials, per subject, with the mean). The table gives every
test with its n, effect size, confidence interval and the mixed model's estimate. Learner
plugins add their own sections (policy maps, gain landscapes, regret) through the
``exokit_study_report`` hook."""

from __future__ import annotations

import base64
import html
import io
import json
from pathlib import Path
from typing import Any

import numpy as np


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, folder: Path, name: str) -> dict[str, str]:
    """PNG and SVG files; the PNG as base64 for the HTML."""
    plt = _plt()
    folder.mkdir(parents=True, exist_ok=True)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    (folder / f"{name}.png").write_bytes(buf.getvalue())
    fig.savefig(folder / f"{name}.svg", format="svg")
    plt.close(fig)
    return {
        "name": name,
        "png": f"{name}.png",
        "svg": f"{name}.svg",
        "b64": base64.b64encode(buf.getvalue()).decode("ascii"),
    }


def _fmt(x: Any, digits: int = 3) -> str:
    if x is None:
        return "–"
    if isinstance(x, float):
        if not np.isfinite(x):
            return "–"
        return f"{x:.{digits}g}"
    return str(x)


def _p(x: Any) -> str:
    return "–" if x is None else (f"{x:.2g}" if x >= 1e-4 else "< 0.0001")


def _stratum_text(r: dict[str, Any]) -> str:
    parts = [f"{k} {v}" for k, v in {**r["stratum"], **r["where"]}.items()]
    return ", ".join(parts) or "all"


def design_figure(meta: dict[str, Any], folder: Path) -> dict[str, str]:
    """Each subject's sessions by period, coloured by condition."""
    plt = _plt()
    rows = meta.get("factors_of_tasks", [])
    subjects = list(dict.fromkeys(r["subject"] for r in rows))
    conds = list(dict.fromkeys(r["condition"] for r in rows))
    periods = max((r["period"] for r in rows), default=0) + 1
    fig, ax = plt.subplots(figsize=(max(4, 1.0 + 0.7 * periods), 0.8 + 0.35 * len(subjects)))
    cmap = plt.get_cmap("tab10")
    for i, s in enumerate(subjects):
        for r in rows:
            if r["subject"] == s:
                ax.barh(i, 0.9, left=r["period"], color=cmap(conds.index(r["condition"]) % 10))
    for j, c in enumerate(conds):
        ax.bar(0, 0, color=cmap(j % 10), label=c)
    ax.set_yticks(range(len(subjects)), subjects)
    ax.set_xticks(np.arange(periods) + 0.45, [str(p + 1) for p in range(periods)])
    ax.set_xlabel("period (position in the subject's order)")
    ax.invert_yaxis()
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    ax.set_title(f"design: {meta.get('design')}, order {meta.get('order', {}).get('scheme')}")
    fig.tight_layout()
    return _save(fig, folder, "design")


def paired_figure(r: dict[str, Any], folder: Path, idx: int) -> dict[str, str]:
    """One line per subject from the reference level's mean to the other level's."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(3.8, 3.6))
    ref, lv = r["ref"], r["level"]
    for s, v in r["subject_means"].items():
        ys = [v.get(ref), v.get(lv)]
        xs = [0, 1] if None not in ys else [i for i, y in enumerate(ys) if y is not None]
        ax.plot(xs, [y for y in ys if y is not None], "o-", color="0.5", alpha=0.7)
        if ys[1] is not None:
            ax.annotate(s, (1, ys[1]), xytext=(4, 0), textcoords="offset points", fontsize=6)
    ax.plot([0, 1], [r["ref_mean"], r["level_mean"]], "s-", color="k", lw=2.5, label="mean")
    ax.set_xticks([0, 1], [ref, lv])
    ax.set_xlim(-0.3, 1.4)
    ax.set_ylabel(f"{r['measure']}" + (f" ({r['unit']})" if r["unit"] else ""))
    ax.set_title(
        f"{_stratum_text(r)}\n{r['test'].split(' (')[0]} p = {_p(r.get('p'))}, "
        f"n = {r['n_subjects']}",
        fontsize=8,
    )
    fig.tight_layout()
    return _save(fig, folder, f"paired_{idx:02d}")


def curve_figures(trials: Any, meta: dict[str, Any], folder: Path) -> list[dict[str, str]]:
    """The ``curve`` field over trials: one line per subject (mean over its sessions) and
    the mean over subjects, per session / setup / learner / condition."""
    field = meta.get("curve")
    if not field or trials.empty or field not in trials:
        return []
    plt = _plt()
    import pandas as pd

    df = trials.copy()
    df["y"] = pd.to_numeric(df[field], errors="coerce")
    keys = [k for k in ("session", "setup", "learner") if df[k].nunique() > 1]
    out = []
    groups = df.groupby(keys, sort=False) if keys else [((), df)]
    for gi, (g, sub) in enumerate(groups):
        fig, ax = plt.subplots(figsize=(5.6, 3.4))
        cmap = plt.get_cmap("tab10")
        for ci, (cond, cs) in enumerate(sub.groupby("condition", sort=False)):
            per = cs.groupby(["subject", "trial"])["y"].mean().unstack("trial")
            for _, row in per.iterrows():
                ax.plot(row.index, row.to_numpy(), "-", color=cmap(ci % 10), alpha=0.3, lw=0.8)
            ax.plot(
                per.columns,
                per.mean().to_numpy(),
                "-",
                color=cmap(ci % 10),
                lw=2.2,
                label=f"{cond} (mean of {len(per)} subjects)"
                if cond != "-"
                else f"mean of {len(per)} subjects",
            )
        ax.set_xlabel("trial")
        ax.set_ylabel(field)
        label = ", ".join(
            f"{k} {v}" for k, v in zip(keys, g if isinstance(g, tuple) else (g,), strict=False)
        )
        ax.set_title(f"learning curve{': ' + label if label else ''}", fontsize=9)
        ax.legend(fontsize=7)
        fig.tight_layout()
        out.append(_save(fig, folder, f"curve_{gi:02d}"))
    return out


def _row_cells(r: dict[str, Any]) -> list[str]:
    mm = r.get("mixed_model") or {}
    fx = (mm.get("fixed") or {}).get(f"condition {r['level']} vs {r['ref']}")
    mm_txt = (
        (
            f"{_fmt(fx['estimate'])} ± {_fmt(fx['se'])} (Wald z p = {_p(fx['p'])}; "
            f"{mm['n_subjects']} subjects, {mm['n_trials']} trials)"
        )
        if fx
        else mm.get("note", "–")
    )
    period = (mm.get("fixed") or {}).get("period (per position)")
    order = r.get("order") or {}
    if order.get("p") is not None:
        order_txt = f"{order['test']}: p = {_p(order['p'])} (n = {order['n_subjects']})"
    else:
        order_txt = order.get("note", "–")
    if period:
        order_txt += f"; period term {_fmt(period['estimate'])} (Wald z p = {_p(period['p'])})"
    if mm.get("dropped"):
        order_txt += "; not in the model: " + ", ".join(
            f"{k} ({v})" for k, v in mm["dropped"].items()
        )
    ci = r.get("ci95")
    eff = r.get("d_z", r.get("g"))
    eff_name = "d_z" if "d_z" in r else "g"
    return [
        _stratum_text(r),
        f"{r['measure']}" + (f" ({r['unit']})" if r["unit"] else ""),
        f"{r['level']} vs {r['ref']}",
        f"{_fmt(r['level_mean'])} vs {_fmt(r['ref_mean'])}",
        _fmt(r.get("diff_mean")),
        f"[{_fmt(ci[0])}, {_fmt(ci[1])}]" if ci else "–",
        f"{eff_name} = {_fmt(eff)}",
        f"{r['test']}: p = {_p(r.get('p'))} (n = "
        f"{r['n_subjects']} subjects)"
        + (
            f"; {r['wilcoxon_test']}: p = {_p(r['wilcoxon_p'])}"
            if r.get("wilcoxon_p") is not None
            else ""
        ),
        mm_txt,
        order_txt,
    ]


HEADER = [
    "rows",
    "measure",
    "contrast",
    "mean (subjects)",
    "difference",
    "95 % CI",
    "effect size",
    "test across subjects",
    "mixed model: condition",
    "order / carry-over",
]


def learner_sections(
    sessions: Any, trials: Any, meta: dict[str, Any], folder: Path, registry: Any = None
) -> tuple[list[dict[str, Any]], list[str]]:
    """The learner plugins' sections (``exokit_study_report``), their figures saved; and a
    line per plugin whose section failed (the report says so instead of stopping)."""
    if registry is None:
        from exokit.registry import Registry

        registry = Registry.discover()
    values, failures = registry.collect_hook(
        "exokit_study_report", sessions=sessions, trials=trials, meta=meta
    )
    plt = _plt()
    sections = []
    for v in values:
        for sec in v:
            figs = []
            for f in sec.get("figures") or []:
                saved = _save(f["figure"], folder, f["name"])
                saved["caption"] = f.get("caption", "")
                figs.append(saved)
            sections.append({**sec, "figures": figs})
    plt.close("all")
    return sections, [f"{f.entry_point} ({f.distribution}): {f.error}" for f in failures]


def _section_md(sec: dict[str, Any]) -> list[str]:
    lines = [f"## {sec['title']}", ""]
    if sec.get("text"):
        lines += [sec["text"], ""]
    tab = sec.get("table")
    if tab and tab.get("rows"):
        lines += ["| " + " | ".join(tab["header"]) + " |", "|" + "---|" * len(tab["header"])]
        lines += [
            "| " + " | ".join(str(c).replace("|", "/") for c in r) + " |" for r in tab["rows"]
        ]
        lines += [""]
    for f in sec["figures"]:
        lines += [f"![{f['caption'] or f['name']}]({f['png']})", ""]
    return lines


def _section_html(sec: dict[str, Any]) -> str:
    parts = [f"<h2>{html.escape(sec['title'])}</h2>"]
    if sec.get("text"):
        parts += [f"<p>{html.escape(p)}</p>" for p in sec["text"].split("\n\n")]
    tab = sec.get("table")
    if tab and tab.get("rows"):
        head = "".join(f"<th>{html.escape(str(h))}</th>" for h in tab["header"])
        body = "".join(
            "<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in r) + "</tr>"
            for r in tab["rows"]
        )
        parts.append(f"<table><tr>{head}</tr>{body}</table>")
    parts += [
        f'<figure><img alt="{f["name"]}" src="data:image/png;base64,{f["b64"]}">'
        f"<figcaption>{html.escape(f['caption'] or f['name'])}</figcaption></figure>"
        for f in sec["figures"]
    ]
    return "\n".join(parts)


def write_report(folder: Path, out: Path | None = None, registry: Any = None) -> dict[str, Any]:
    """Write ``report.html``, ``summary.md``, ``stats.json`` and the figures; their paths.
    ``registry``: where the learner plugins' sections come from (default: discovered)."""
    from exokit.study.stats import analyse
    from exokit.study.store import read_results

    folder = Path(folder)
    out = Path(out) if out else folder / "report"
    sessions, trials, meta = read_results(folder)
    stats = analyse(trials, meta)
    out.mkdir(parents=True, exist_ok=True)
    (out / "stats.json").write_text(json.dumps(stats, indent=1, default=str))
    figs = [design_figure(meta, out)]
    for i, r in enumerate(stats["results"]):
        figs.append(paired_figure(r, out, i))
    figs += curve_figures(trials, meta, out)
    sections, section_failures = learner_sections(sessions, trials, meta, out, registry)
    n_sess = len(sessions)
    failed = (
        json.loads((folder / "failed.json").read_text())
        if (folder / "failed.json").exists()
        else {}
    )
    title = f"study {meta.get('study')}"
    prov = (
        f"exokit {meta.get('exokit_version')}, study file {Path(str(meta.get('study_file'))).name} "
        f"(sha256 {str(meta.get('study_sha256'))[:12]}), base manifests "
        + ", ".join(
            f"{n} (sha256 {b['sha256'][:12]})" for n, b in meta.get("base_manifests", {}).items()
        )
    )
    lines = [
        f"# {title}",
        "",
        f"{stats['n_subjects']} subjects, {n_sess} sessions, "
        f"{len(trials)} trials; design {meta.get('design')}, order "
        f"{meta.get('order', {}).get('scheme')}, "
        f"{meta.get('order', {}).get('washout_trials')} leading trial(s) of each session left "
        "out by the study as washout.",
        "",
        f"Provenance: {prov}.",
        "",
    ]
    if failed:
        lines += [
            f"**{len(failed)} task(s) failed** and are not in the tables: "
            + "; ".join(f"{k}: {v}" for k, v in failed.items()),
            "",
        ]
    lines += ["| " + " | ".join(HEADER) + " |", "|" + "---|" * len(HEADER)]
    lines += [
        "| " + " | ".join(c.replace("|", "/") for c in _row_cells(r)) + " |"
        for r in stats["results"]
    ]
    lines += ["", "Figures: " + ", ".join(f"{f['png']} / {f['svg']}" for f in figs), ""]
    for sec in sections:
        lines += _section_md(sec)
    if section_failures:
        lines += ["Report sections that failed: " + "; ".join(section_failures), ""]
    (out / "summary.md").write_text("\n".join(lines))
    table = "".join(
        "<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in _row_cells(r)) + "</tr>"
        for r in stats["results"]
    )
    imgs = "".join(
        f'<figure><img alt="{f["name"]}" src="data:image/png;base64,{f["b64"]}">'
        f"<figcaption>{f['name']}</figcaption></figure>"
        for f in figs
    )
    doc = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}</title>
<style>body{{font-family:sans-serif;margin:1.5em;max-width:1400px}}
table{{border-collapse:collapse;font-size:12px}}td,th{{border:1px solid #bbb;padding:3px 6px;
vertical-align:top}}figure{{display:inline-block;margin:6px}}img{{max-width:600px}}</style>
<script>/* the report checks itself: how many of its figures the browser decoded */
window.addEventListener("load", () => {{
  const im = Array.from(document.images);
  document.body.dataset.figures = im.length;
  document.body.dataset.figuresRendered = im.filter(i => i.complete && i.naturalWidth > 0).length;
}});</script>
</head><body><h1>{html.escape(title)}</h1>
<p>{html.escape(lines[2])}</p><p>{html.escape("Provenance: " + prov)}</p>
{f"<p><b>{len(failed)} task(s) failed</b></p>" if failed else ""}
<h2>Statistics (the subject is the unit)</h2>
<table><tr>{"".join(f"<th>{h}</th>" for h in HEADER)}</tr>{table}</table>
<h2>Figures</h2>{imgs}
{"".join(_section_html(s) for s in sections)}
{
        "<p><b>Report sections that failed:</b> "
        + html.escape("; ".join(section_failures))
        + "</p>"
        if section_failures
        else ""
    }
</body></html>"""
    (out / "report.html").write_text(doc, encoding="utf-8")
    return {
        "html": str(out / "report.html"),
        "markdown": str(out / "summary.md"),
        "stats": str(out / "stats.json"),
        "figures": [f["png"] for f in figs] + [f["png"] for s in sections for f in s["figures"]],
        "sections": [s["title"] for s in sections],
        "sections_markdown": ["\n".join(_section_md(s)) for s in sections],
        "section_failures": section_failures,
    }

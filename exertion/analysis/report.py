"""The agreement report: tables, Bland-Altman plots per pair, an HTML page."""

from __future__ import annotations

import html
import itertools
from pathlib import Path

import numpy as np

from exertion.io.atomic import atomic_write_text
from exertion.io.figures import pyplot, save
from exertion.io.jsonsafe import dumps


def bland_altman(ag, out: Path) -> list[Path]:
    plt = pyplot()
    files = []
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for (i, a), (j, b) in itertools.combinations(enumerate(ag.annotators), 2):
        fig, ax = plt.subplots(figsize=(6, 4.2))
        allm, alld = [], []
        for c, ch in enumerate(ag.channels):
            va, vb = ag.values[:, i, c], ag.values[:, j, c]
            ok = np.isfinite(va) & np.isfinite(vb)
            m, d = (va[ok] + vb[ok]) / 2 * 100, (va[ok] - vb[ok]) * 100
            ax.scatter(m, d, s=22, label=ch, color=colours[c % len(colours)], alpha=0.8)
            allm += list(m)
            alld += list(d)
        if alld:
            bias, sd = float(np.mean(alld)), float(np.std(alld, ddof=1)) if len(alld) > 1 else 0
            for y, style in ((bias, "-"), (bias + 1.96 * sd, "--"), (bias - 1.96 * sd, "--")):
                ax.axhline(y, color="#555", ls=style, lw=1)
            ax.set_title(f"{a} vs {b}: bias {bias:+.1f}, limits of agreement "
                         f"{bias - 1.96 * sd:+.1f} to {bias + 1.96 * sd:+.1f}", fontsize=10)
        ax.set_xlabel("mean of the two (0-100)")
        ax.set_ylabel(f"{a} - {b} (0-100)")
        ax.legend(fontsize=8)
        files.append(save(fig, out / f"bland-altman-{a}-{b}.png", dpi=110))
    return files


def write_report(ag, session, pose_set: str, out: Path) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    plots = bland_altman(ag, out)
    summary = {"session": session.folder.name, "pose_set": pose_set,
               "annotators": ag.annotators, "poses": len(ag.poses), "by_channel": ag.rows,
               "curves": ag.curves}
    atomic_write_text(out / "agreement.json", dumps(summary, indent=2) + "\n")

    def f(x, d=2):
        return "–" if x is None or not np.isfinite(x) else f"{x:.{d}f}"
    rows = "".join(
        f"<tr><td>{html.escape(ch)}</td><td>{r['targets']}</td><td>{f(r['mad_pct'], 1)}</td>"
        f"<td>{f(r['icc2_1'])}</td><td>{f(r['icc3_k'])}</td><td>{f(r['alpha_interval'])}</td>"
        "</tr>" for ch, r in ag.rows.items())
    curve_rows = "".join(
        f"<tr><td>{html.escape(pair)}</td><td>{html.escape(ch)}</td><td>{v['seconds']:.0f}</td>"
        f"<td>{f(v['mad_pct'], 1)}</td><td>{f(v['r'])}</td></tr>"
        for pair, chans in ag.curves.items() for ch, v in chans.items())
    overall = ag.rows["overall"]
    page = f"""<!doctype html><html><head><meta charset="utf-8">
<title>Agreement: {html.escape(session.folder.name)}</title>
<style>body{{font-family:sans-serif;max-width:60em;margin:2em auto;color:#222}}
table{{border-collapse:collapse;margin:1em 0}}td,th{{border:1px solid #ccc;padding:4px 10px;
text-align:right}}td:first-child,th:first-child{{text-align:left}}img{{max-width:100%}}</style>
</head><body>
<h1>Inter-annotator agreement</h1>
<p>Session <b>{html.escape(session.folder.name)}</b>, pose set <b>{html.escape(pose_set)}</b>:
{len(ag.annotators)} annotators ({html.escape(', '.join(ag.annotators))}) keyed
{len(ag.poses)} representative poses independently (blind mode: each saw only the poses, not
the others' keys). Values are blend-shape intensities from 0 to 1.</p>
<h2>Methods</h2>
<p>Mean absolute difference: for each pose, the mean absolute difference over all pairs of
annotators, averaged over poses, in percent of the channel's range. ICC(2,1): two-way random
effects, absolute agreement, single rater; ICC(3,k): two-way mixed effects, consistency, mean of
k raters (Shrout &amp; Fleiss 1979; computed with pingouin). Krippendorff's alpha at the
interval level (krippendorff package), which allows missing values. "Overall" pools every
channel's poses as units. Bland-Altman plots show, per pair, the difference against the mean
with the bias and the 95 % limits of agreement (bias ± 1.96 SD).</p>
<h2>Results</h2>
<p>Overall, annotators differed by <b>{f(overall['mad_pct'], 1)} %</b> of the range on
average (the reference study: 11 %), ICC(2,1) = {f(overall['icc2_1'])}, Krippendorff's
alpha = {f(overall['alpha_interval'])}.</p>
<table><tr><th>channel</th><th>poses</th><th>mean |diff| (%)</th><th>ICC(2,1)</th>
<th>ICC(3,k)</th><th>alpha (interval)</th></tr>{rows}</table>
{"<h2>Whole curves</h2><p>Where annotators keyed the same span, frame by frame:</p>"
 "<table><tr><th>pair</th><th>channel</th><th>seconds</th><th>mean |diff| (%)</th>"
 "<th>Pearson r</th></tr>" + curve_rows + "</table>" if curve_rows else ""}
<h2>Bland-Altman</h2>
{"".join(f'<p><img src="{p.name}" alt="{html.escape(p.stem)}"></p>' for p in plots)}
</body></html>
"""
    atomic_write_text(out / "report.html", page)
    return summary

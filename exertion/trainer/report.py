"""The training report: the CV tables (both schemes, every model, the
thesis's figures beside them), predicted against keyed curves over time,
heart rate predicted against measured, and the search surfaces."""

from __future__ import annotations

import html
from pathlib import Path

import numpy as np

from exertion.io.atomic import atomic_write_text
from exertion.io.figures import pyplot
from exertion.io.figures import save
from exertion.trainer.training import MODEL_LABELS, MODELS

THESIS_RMSE = {"mouth_open": 17.14, "mouth_stretch": 17.83, "eye_squint": 21.6, "brows": 25.78}
SCHEME_LABELS = {"participants": "leave one participant out",
                 "blocks": "contiguous time blocks (5 per session)"}
COLOURS = {"keyed": "#222222", "svr": "#1f77b4", "game_rule": "#d62728",
           "boosted_trees": "#2ca02c", "multi_output": "#9467bd"}


def curve_plots(res, out: Path) -> list[Path]:
    """Per channel: keyed against out-of-fold predictions over time, one
    panel per session (the selection scheme's folds)."""
    plt = pyplot()
    files = []
    keys = list(dict.fromkeys(res.rows["key"]))
    t = res.rows["video_time_s"]
    for ch in res.channels:
        fig, axes = plt.subplots(len(keys), 1, figsize=(9, 2.6 * len(keys)), squeeze=False)
        for ax, key in zip(axes[:, 0], keys):
            m = res.rows["key"] == key
            ax.plot(t[m], 100 * res.rows["targets"][ch][m], color=COLOURS["keyed"], lw=2,
                    label="keyed (normalised)")
            for model in MODELS:
                p = res.oof[res.selection][model][ch][m]
                if np.isfinite(p).any():
                    ax.plot(t[m], 100 * np.clip(p, 0, 1), color=COLOURS[model],
                            lw=1.6 if model == "svr" else 1.0,
                            ls="-" if model == "svr" else "--", label=MODEL_LABELS[model])
            ax.set_ylim(-3, 103)
            ax.set_ylabel("0-100")
            ax.set_title(f"{ch} - {key} (out-of-fold, {SCHEME_LABELS[res.selection]})",
                         fontsize=10)
            ax.grid(alpha=0.3)
        axes[-1, 0].set_xlabel("video time (s)")
        axes[0, 0].legend(fontsize=7, ncol=3, loc="upper left")
        files.append(save(fig, out / f"curves-{ch}.png"))
    return files


def heart_rate_plot(res, out: Path) -> Path | None:
    if not res.heart_rate:
        return None
    plt = pyplot()
    n = len(res.heart_rate)
    fig, axes = plt.subplots(n, 1, figsize=(9, 2.6 * n), squeeze=False)
    for ax, h in zip(axes[:, 0], res.heart_rate):
        ax.plot(h["time"], h["measured"], color="#222", lw=2, label="measured")
        ax.plot(h["time"], h["default"], color="#ff7f0e", lw=1.4,
                label=f"default formula (r {h['default_r']:.2f}, RMSE "
                      f"{h['default_rmse_bpm']:.1f} bpm)")
        ax.plot(h["time"], h["refit"], color="#17becf", lw=1.4, ls="--",
                label=f"refitted to this session (r {h['refit_r']:.2f}, RMSE "
                      f"{h['refit_rmse_bpm']:.1f} bpm)")
        ax.set_title(f"heart rate - {h['session']} (from the motion's power, run freely)",
                     fontsize=10)
        ax.set_ylabel("bpm")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="lower right")
    axes[-1, 0].set_xlabel("video time (s)")
    return save(fig, out / "heart-rate.png")


def search_plot(res, out: Path) -> Path:
    plt = pyplot()
    n = len(res.fits)
    fig, axes = plt.subplots(1, n, figsize=(3.3 * n, 3.2), squeeze=False)
    for ax, f in zip(axes[0], res.fits):
        pts = np.array([p for p, _ in f.searched])
        err = 100 * np.array([e for _, e in f.searched])
        # colours span best .. twice the best: the far corners would wash out the rest
        sc = ax.scatter(pts[:, 1], pts[:, 0], c=err, s=18, cmap="viridis_r",
                        vmin=err.min(), vmax=min(err.max(), 2 * err.min()))
        ax.plot(np.log10(f.gamma), np.log10(f.C), "r+", ms=14, mew=2)
        ax.set_xlabel("log10 gamma")
        ax.set_ylabel("log10 C")
        ax.set_title(f"{f.channel}: CV RMSE (best {100 * f.cv_rmse:.1f})", fontsize=10)
        fig.colorbar(sc, ax=ax, shrink=0.8, extend="max")
    return save(fig, out / "search.png")


def response_plot(res, out: Path) -> Path | None:
    """What each SVR learnt: the channel against power at three levels of
    rcn (EPOC at its training median, work from power), inside the span
    predictions hold inputs to."""
    if "power_w" not in res.inputs or "rcn" not in res.inputs:
        return None
    plt = pyplot()
    lo = {k: v[0] for k, v in res.ranges.items()}
    hi = {k: v[1] for k, v in res.ranges.items()}
    power = np.linspace(lo["power_w"], hi["power_w"], 120)
    levels = np.linspace(lo["rcn"], hi["rcn"], 3)
    n = len(res.fits)
    fig, axes = plt.subplots(1, n, figsize=(3.3 * n, 3.0), squeeze=False, sharey=True)
    for ax, f in zip(axes[0], res.fits):
        for r, style in zip(levels, ("-", "--", ":")):
            cols = {"power_w": power, "work_j": power * res.row_step_s,
                    "rcn": np.full_like(power, r)}
            for k in res.inputs:
                cols.setdefault(k, np.full_like(power, (lo[k] + hi[k]) / 2))
            if "epoc" in res.inputs:
                cols["epoc"] = np.full_like(power, res.medians.get("epoc", lo["epoc"]))
            X = np.column_stack([cols[k] for k in res.inputs])
            y = np.clip(f.svr.predict(f.scaler.transform(X)), 0, 1)
            ax.plot(power, 100 * y, style, color=COLOURS["svr"], label=f"rcn {r:.2f}")
        ax.set_title(f.channel, fontsize=10)
        ax.set_xlabel("power (W)")
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("0-100 (expressivity 1)")
    axes[0, 0].legend(fontsize=7)
    return save(fig, out / "response.png")


def _f(x, d=1):
    return "–" if x is None or not np.isfinite(x) else f"{x:.{d}f}"


def cv_table(res, scheme: str) -> str:
    win = res.winners(scheme)
    head = "".join(f"<th>{html.escape(MODEL_LABELS[m])}</th>" for m in MODELS)
    body = []
    for ch in res.channels:
        cells = []
        for m in MODELS:
            v = res.cv[ch][m][scheme]
            cell = _f(v)
            cells.append(f"<td><b>{cell}</b></td>" if m == win[ch] else f"<td>{cell}</td>")
        body.append(f"<tr><td>{html.escape(ch)}</td>{''.join(cells)}"
                    f"<td>{_f(THESIS_RMSE.get(ch, float('nan')), 2)}</td></tr>")
    return (f"<h3>{html.escape(SCHEME_LABELS[scheme])}"
            f"{' (selects C and gamma)' if scheme == res.selection else ''}</h3>"
            f"<table><tr><th>channel</th>{head}<th>thesis (training RMSE)</th></tr>"
            f"{''.join(body)}</table>")


def verdict(res) -> list[str]:
    lines = []
    for scheme in res.schemes:
        w = res.winners(scheme)
        by = {}
        for ch, m in w.items():
            by.setdefault(m, []).append(ch)
        parts = [f"{MODEL_LABELS[m]} on {', '.join(chs)}" for m, chs in by.items()]
        lines.append(f"{SCHEME_LABELS[scheme]}: lowest RMSE - " + "; ".join(parts) + ".")
    return lines


def write_report(res, folder: Path, provenance: dict) -> Path:
    out = Path(folder) / "report"
    out.mkdir(parents=True, exist_ok=True)
    curves = curve_plots(res, out)
    hr = heart_rate_plot(res, out)
    search = search_plot(res, out)
    response = response_plot(res, out)

    def img(p):
        return f'<img src="report/{p.name}" alt="{html.escape(p.stem)}">' if p else ""
    fits = "".join(
        f"<tr><td>{html.escape(f.channel)}</td><td>{f.C:.3g}</td><td>{f.gamma:.3g}</td>"
        f"<td>{_f(100 * f.cv_rmse)}</td><td>{len(f.svr.support_)}</td>"
        f"<td>{'yes' if f.at_edge else ''}</td></tr>" for f in res.fits)
    hr_rows = "".join(
        f"<tr><td>{html.escape(h['session'])}</td><td>{_f(h['default_r'], 2)}</td>"
        f"<td>{_f(h['default_rmse_bpm'])}</td><td>{_f(h['refit_r'], 2)}</td>"
        f"<td>{_f(h['refit_rmse_bpm'])}</td><td>{h['step_s']:g} s</td></tr>"
        for h in res.heart_rate)
    gen = provenance.get("generated_data")
    page = f"""<!doctype html><html><head><meta charset="utf-8">
<title>exertion training report</title>
<style>body{{font-family:sans-serif;max-width:1000px;margin:2em auto;color:#222}}
table{{border-collapse:collapse;margin:0.5em 0 1.5em}}td,th{{border:1px solid #ccc;
padding:3px 8px;text-align:right}}td:first-child,th:first-child{{text-align:left}}
img{{max-width:100%;margin:0.5em 0}}.note{{background:#fff6d5;padding:0.6em}}</style>
</head><body>
<h1>Expression models</h1>
<p>{res.rows_usable} usable rows of {res.rows_total} from
{len(set(res.rows['key']))} keyed session(s), participants
{html.escape(', '.join(sorted(set(res.rows['participant']))))}; inputs
<code>{html.escape(', '.join(res.inputs))}</code>; targets each channel divided by the
annotator's maximum (expressivity); RMSE on the 0-100 scale. Trained in {res.seconds:.0f} s;
the C/gamma search ran {html.escape(res.search.get("where", "here"))}
({html.escape(", ".join(f"{k} {v:.1f} s" for k, v in res.search.get("seconds", {}).items()))}).</p>
{'<p class="note">Trained on generated sample sessions, not on real participants.</p>'
 if gen else ''}
{''.join(f'<p class="note">{html.escape(n)}</p>' for n in res.notes)}
<h2>Cross-validated RMSE (lowest per channel in bold)</h2>
{''.join(cv_table(res, s) for s in res.schemes)}
<ul>{''.join(f'<li>{html.escape(v)}</li>' for v in verdict(res))}</ul>
<p>The thesis's figures are training errors on 17 real participants; these are
cross-validated, so a model that merely memorises scores worse here than it would there.</p>
<h2>Chosen hyper-parameters</h2>
<table><tr><th>channel</th><th>C</th><th>gamma</th><th>CV RMSE</th><th>support vectors</th>
<th>at grid edge</th></tr>{fits}</table>
{img(search)}
<h2>What the models learnt</h2>
<p>Each channel against mechanical power at low, middle and high rcn (EPOC at its median),
over the span predictions hold their inputs to.</p>
{img(response)}
<h2>Predicted against keyed, over time</h2>
{''.join(img(c) for c in curves)}
<h2>Heart rate predicted from motion against measured</h2>
<table><tr><th>session</th><th>default r</th><th>default RMSE (bpm)</th><th>refit r</th>
<th>refit RMSE (bpm)</th><th>step</th></tr>{hr_rows}</table>
<p>Both run freely from the first measured value, as a game would. The default is the
thesis's formula with its published constants on 60 s mean power: it moves over minutes. Where
it lags far behind while the refit tracks, these sessions' heart rate follows power faster
than that (the bundled samples are compressed in time); <code>exertion train --metabolic
fitted</code> stores the refitted formula in the model instead.</p>
{img(hr)}
</body></html>
"""
    path = Path(folder) / "report.html"
    atomic_write_text(path, page)
    return path

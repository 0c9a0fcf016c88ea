"""The report's Plotly figures, built in Python (SVG traces only: no WebGL, so every plot
renders in a headless browser too) and embedded as HTML fragments."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

ARM = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728")
"""Actuator colours a1..a4, as the animation's (schonflies_env.envs.render.ARM_COLOURS)."""
PLOT_CONFIG = {"displaylogo": False, "responsive": True}


def html(fig: Any, div_id: str) -> str:
    """The figure as a ``<div>`` + its Plotly.newPlot call (the bundle is loaded once)."""
    import plotly.io as pio

    return pio.to_html(fig, include_plotlyjs=False, full_html=False, div_id=div_id,
                       config=PLOT_CONFIG)


def _go() -> Any:
    import plotly.graph_objects as go

    return go


def _layout(fig: Any, title: str, height: int = 420) -> Any:
    fig.update_layout(title=title, height=height, template="plotly_white",
                      margin={"l": 60, "r": 20, "t": 60, "b": 50})
    return fig


def aggregate_intervals(est: dict[str, dict[str, Any]]) -> Any:
    """IQM and optimality gap of the normalised score per policy, with their CIs."""
    from plotly.subplots import make_subplots

    go = _go()
    names = sorted(est, key=lambda p: -est[p]["iqm"][0])
    fig = make_subplots(rows=1, cols=2, subplot_titles=(
        "IQM (higher is better)", "optimality gap to the baseline (lower is better)"),
        shared_yaxes=True)
    for col, key in ((1, "iqm"), (2, "optimality_gap")):
        v = np.array([est[p][key] for p in names])
        fig.add_trace(go.Scatter(x=v[:, 0], y=names, mode="markers", showlegend=False,
                                 marker={"size": 9, "color": "#333"},
                                 error_x={"type": "data", "symmetric": False,
                                          "array": v[:, 2] - v[:, 0],
                                          "arrayminus": v[:, 0] - v[:, 1]}),
                      row=1, col=col)
    fig.update_xaxes(title_text="normalised score ITAE*_baseline / ITAE*", row=1, col=1)
    fig.update_xaxes(title_text="mean shortfall below 1", row=1, col=2)
    return _layout(fig, "Aggregate normalised score, 95 % stratified-bootstrap CIs (rliable)",
                   height=120 + 40 * len(names))


def performance_profiles(est: dict[str, dict[str, Any]], taus: np.ndarray) -> Any:
    """Score distributions: fraction of episodes with normalised score > τ, CI bands."""
    go = _go()
    fig = go.Figure()
    for i, (p, e) in enumerate(est.items()):
        colour = f"hsl({(37 * i) % 360},65%,45%)"
        fig.add_trace(go.Scatter(x=taus, y=e["profile_high"], mode="lines", line={"width": 0},
                                 showlegend=False, hoverinfo="skip", legendgroup=p))
        fig.add_trace(go.Scatter(x=taus, y=e["profile_low"], mode="lines", line={"width": 0},
                                 fill="tonexty", fillcolor=colour.replace("hsl", "hsla")
                                 .replace("%)", "%,0.15)"), showlegend=False,
                                 hoverinfo="skip", legendgroup=p))
        fig.add_trace(go.Scatter(x=taus, y=e["profile"], mode="lines", name=p,
                                 line={"color": colour}, legendgroup=p))
    fig.update_xaxes(type="log", title_text="τ (normalised score ITAE*_baseline / ITAE*)")
    fig.update_yaxes(title_text="fraction of episodes with score > τ", range=[0, 1.02])
    return _layout(fig, "Performance profiles (rliable), 95 % CI bands")


def improvement_heatmap(names: Sequence[str], m: np.ndarray) -> Any:
    """P(row policy better than column policy) over the recoverable episodes."""
    go = _go()
    text = [[("" if math.isnan(v) else f"{v:.2f}") for v in row] for row in m]
    fig = go.Figure(go.Heatmap(z=m, x=list(names), y=list(names), zmin=0, zmax=1,
                               colorscale="RdBu", text=text, texttemplate="%{text}",
                               colorbar={"title": "P(X > Y)"}))
    fig.update_yaxes(autorange="reversed", title_text="X")
    fig.update_xaxes(title_text="Y")
    return _layout(fig, "Probability of improvement P(X > Y) (rliable)",
                   height=200 + 45 * len(names))


def itae_box(records: Sequence[dict[str, Any]], policies: Sequence[str]) -> Any:
    """ITAE* per policy on the recoverable track (finished runs; lost runs counted apart)."""
    go = _go()
    fig = go.Figure()
    for p in policies:
        v = [r["itae_star"] for r in records if r["policy"] == p and r["track"] ==
             "recoverable" and not r["failed"] and not r["lost"]]
        lost = sum(r["policy"] == p and r["track"] == "recoverable" and r["lost"]
                   for r in records)
        if v:
            fig.add_trace(go.Box(y=v, name=f"{p} (lost {lost})", boxpoints="outliers"))
    fig.update_yaxes(type="log", title_text="ITAE* of the finished runs")
    fig.update_layout(showlegend=False)
    return _layout(fig, "ITAE* per policy, recoverable track (lost runs: in the label)")


def fdi_roc(fdi: dict[str, Any], controller: str = "") -> Any:
    """ROC of the TDE residual (threshold factor swept) with the operating point."""
    go = _go()
    fig = go.Figure()
    for k, d in fdi["roc"].items():
        if k == "factor":
            continue
        det = [math.nan if v is None else v for v in d["detection"]]
        auc = fdi["auc"].get(k)
        fig.add_trace(go.Scatter(
            x=d["false_alarm"], y=det, mode="lines",
            name=f"{k} (AUC {'—' if auc is None else f'{auc:.3f}'})",
            line={"width": 3 if k == "overall" else 1.5,
                  "dash": "solid" if k == "overall" else "dash"}))
    op = fdi["operating_point"]
    fig.add_trace(go.Scatter(x=[op["false_alarm_runs"]["estimate"]],
                             y=[op["detection_pairs"]["estimate"]], mode="markers",
                             marker={"size": 12, "color": "black", "symbol": "circle"},
                             name=f"operating point (factor {op['factor']:g})"))
    fig.update_xaxes(title_text="false-alarm rate (held-out fault-free runs)",
                     range=[-0.02, 1.02])
    fig.update_yaxes(title_text="detection probability", range=[-0.02, 1.02])
    return _layout(fig, f"ROC of the TDE residual under {controller or fdi.get('controller')}"
                   " (threshold factor swept)")


def fdi_delays(fdi: dict[str, Any]) -> Any:
    """Detection delay per fault kind at the operating point."""
    go = _go()
    fig = go.Figure()
    for g, v in fdi["delays_raw_s"].items():
        if v:
            fig.add_trace(go.Box(y=[1e3 * x for x in v], name=f"{g} ({len(v)})",
                                 boxpoints="all", jitter=0.4, pointpos=0))
    fig.update_yaxes(type="log", title_text="detection delay [ms]")
    fig.update_layout(showlegend=False)
    return _layout(fig, "Detection delay at the operating point (detected actuator-runs)")


def fdi_confusion(fdi: dict[str, Any]) -> Any:
    """Isolation over (run, actuator): faulty/healthy against flagged/not."""
    go = _go()
    iso = fdi["isolation"]
    n_pairs = 4 * iso["exact_match"]["n"]
    tp, fp, fn = iso["tp"], iso["fp"], iso["fn"]
    z = [[tp, fn], [fp, n_pairs - tp - fp - fn]]
    fig = go.Figure(go.Heatmap(z=z, x=["flagged", "not flagged"], y=["faulty", "healthy"],
                               colorscale="Blues", text=[[str(v) for v in row] for row in z],
                               texttemplate="%{text}", showscale=False))
    fig.update_yaxes(autorange="reversed", title_text="actuator (ground truth)")
    fig.update_xaxes(title_text="FDI (any alarm after the warm-up)")
    return _layout(fig, f"Isolation confusion matrix over {n_pairs} (run, actuator) pairs: "
                   f"precision {iso['precision']:.3f}, recall {iso['recall']:.3f}",
                   height=360)


ISOLATION_COLUMNS = ("faulty, isolated", "faulty, missed", "healthy, flagged", "healthy, clear")


def isolation_counts(records: Sequence[dict[str, Any]], policy: str) -> np.ndarray:
    """(4 actuators, ISOLATION_COLUMNS) counts over ``policy``'s records with an ``fdi``:
    the faulted actuators against the isolated ones, run by run."""
    m = np.zeros((4, 4), dtype=int)
    for r in records:
        if r["policy"] != policy or not r.get("fdi"):
            continue
        iso = set(r["fdi"].get("isolated") or ())
        for a in range(1, 5):
            faulty, flagged = a in r["actuators"], a in iso
            m[a - 1, (0 if flagged else 1) if faulty else (2 if flagged else 3)] += 1
    return m


def fdi_isolation(records: Sequence[dict[str, Any]], policy: str) -> Any:
    """Per actuator: faulty runs isolated or missed, healthy runs flagged or clear."""
    go = _go()
    m = isolation_counts(records, policy)
    fig = go.Figure(go.Heatmap(z=m, x=list(ISOLATION_COLUMNS), y=["a1", "a2", "a3", "a4"],
                               colorscale="Blues", text=m.astype(str), texttemplate="%{text}",
                               showscale=False))
    fig.update_yaxes(autorange="reversed", title_text="actuator")
    return _layout(fig, f"Isolation per actuator, {policy}'s runs of this results folder "
                   "(records' fdi)", height=340)


def learning_curves(groups: dict[str, list[dict[str, Any]]], bands: dict[str, Any]) -> Any:
    """Validation ITAE over training, every seed and the median with its range as a band."""
    go = _go()
    fig = go.Figure()
    for i, (g, runs) in enumerate(groups.items()):
        colour = f"hsl({(67 * i + 200) % 360},60%,45%)"
        b = bands[g]
        fig.add_trace(go.Scatter(x=b["timesteps"], y=b["high"], mode="lines",
                                 line={"width": 0}, showlegend=False, hoverinfo="skip"))
        fig.add_trace(go.Scatter(x=b["timesteps"], y=b["low"], mode="lines",
                                 line={"width": 0}, fill="tonexty",
                                 fillcolor=colour.replace("hsl", "hsla").replace("%)",
                                                                                 "%,0.18)"),
                                 name=f"{g}: range over {len(runs)} seed(s)"))
        fig.add_trace(go.Scatter(x=b["timesteps"], y=b["median"], mode="lines",
                                 line={"color": colour, "width": 3}, name=f"{g}: median"))
        for r in runs:
            fig.add_trace(go.Scatter(x=r["timesteps"], y=r["itae"], mode="lines+markers",
                                     line={"color": colour, "width": 1}, opacity=0.5,
                                     marker={"size": 4}, name=f"seed {r['seed']}"))
    fig.update_xaxes(title_text="timesteps")
    fig.update_yaxes(type="log", title_text="mean ITAE* on the validation scenarios")
    return _layout(fig, "Learning curves (evaluations.csv of each run)")


def ratio_bars(rows: Sequence[dict[str, Any]]) -> Any:
    """Each agent's paired median ITAE* ratio to its base, with its CI."""
    go = _go()
    ok = [r for r in rows if r["ratio"] is not None]
    v = np.array([r["ratio"] for r in ok], dtype=float).reshape(-1, 3)
    fig = go.Figure(go.Scatter(
        x=v[:, 0], y=[f"{r['policy']} / {r['base']}" for r in ok], mode="markers",
        marker={"size": 10}, error_x={"type": "data", "symmetric": False,
                                      "array": v[:, 2] - v[:, 0],
                                      "arrayminus": v[:, 0] - v[:, 1]}))
    fig.add_vline(x=1.0, line_dash="dash", line_color="grey")
    fig.update_xaxes(type="log", title_text="median ITAE*(agent) / median ITAE*(base), paired")
    return _layout(fig, "Each agent against its base (recoverable track, 95 % CI)",
                   height=160 + 40 * len(ok))


def episode(trace: Any, onsets: dict[int, float], first_alarm: np.ndarray,
            record_alarm: float | None, every: int) -> Any:
    """Joint errors and torques against the limit, fault onsets and FDI alarms marked."""
    from plotly.subplots import make_subplots

    go = _go()
    t = trace.t[::every]
    fig = make_subplots(rows=2, cols=1, shared_xaxes=True, vertical_spacing=0.08,
                        subplot_titles=("measured joint error Θ − Θ_d [mrad]",
                                        "saturated torque command [N m]"))
    for a in range(4):
        c = ARM[a]
        fig.add_trace(go.Scatter(x=t, y=1e3 * trace.joint_error[::every, a], mode="lines",
                                 name=f"a{a + 1}", line={"color": c, "width": 1.2},
                                 legendgroup=f"a{a + 1}"), row=1, col=1)
        fig.add_trace(go.Scatter(x=t, y=trace.torque[::every, a], mode="lines",
                                 name=f"a{a + 1} torque", line={"color": c, "width": 1.2},
                                 legendgroup=f"a{a + 1}", showlegend=False), row=2, col=1)
        if np.isfinite(first_alarm[a]):
            k = int(np.searchsorted(trace.t, first_alarm[a]))
            fig.add_trace(go.Scatter(
                x=[first_alarm[a]], y=[1e3 * trace.joint_error[k, a]], mode="markers",
                marker={"symbol": "star", "size": 14, "color": c,
                        "line": {"color": "black", "width": 1}},
                name=f"FDI alarm a{a + 1} ({first_alarm[a]:.3f} s)"), row=1, col=1)
    for lim in (trace.tau_max, -trace.tau_max):
        fig.add_hline(y=lim, line_dash="dash", line_color="black", row=2, col=1)
    at: dict[float, list[int]] = {}
    for a, on in sorted(onsets.items()):
        at.setdefault(on, []).append(a)
    for on, acts in at.items():  # one line and label per onset time
        colour = ARM[acts[0]] if len(acts) == 1 else "crimson"
        fig.add_vline(x=on, line_dash="dot", line_color=colour)
        fig.add_annotation(x=on, y=1.02, yref="paper", showarrow=False, yanchor="bottom",
                           text="fault " + ", ".join(f"a{a + 1}" for a in acts),
                           font={"color": colour}, xanchor="left")
    if record_alarm is not None:
        fig.add_vline(x=record_alarm, line_dash="dashdot", line_color="goldenrod")
    fig.update_xaxes(title_text="t [s]", row=2, col=1)
    return _layout(fig, "", height=640)


__all__ = ["aggregate_intervals", "episode", "fdi_confusion", "fdi_delays", "fdi_roc",
           "html", "improvement_heatmap", "itae_box", "learning_curves",
           "performance_profiles", "ratio_bars"]

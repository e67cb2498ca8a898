"""The tuning page: Panel widgets and Bokeh figures around a ``TuningSession``.

Every slider release (``value_throttled``) or variant change reruns the compiled simulation and
replaces the data of the figures' ``ColumnDataSource`` objects; the time from the change to the
updated data is shown on the page (``redraw ... ms``) and kept in ``TuningPage.redraw_ms``.
A robot scenario (``n`` joints) gets a joint selector: the time plots and the headline
metrics show the selected joint (changing it swaps the plotted data without a rerun), and a
table below the controls gives every joint's metrics.
"""

from __future__ import annotations

import io
import math
import time
from typing import Any

import numpy as np

from .. import _validate as v
from ._session import VARIANTS, PlotData, Settings, TuningSession

#: Slider definitions: name -> (label, start, end, step); values in the slider's unit.
SLIDERS: dict[str, tuple[str, float, float, float]] = {
    "lambda": ("Λ [1/s] (eq. 14)", 1.0, 60.0, 0.5),
    "log10_k_c": ("log₁₀ K_c (eq. 15)", 2.0, 8.0, 0.05),
    "a_c_k_c": ("A_c·K_c (eq. 15)", 0.05, 1.95, 0.05),
    "tau_ms": ("τ [ms] (eq. 22)", 0.1, 20.0, 0.1),
    "noise_milli": ("noise σ [mm or mrad]", 0.0, 5.0, 0.05),
    "mismatch": ("model mismatch: model inertia × (m̃ or a_m)", 0.2, 3.0, 0.05),
}


def _finite(x: np.ndarray) -> np.ndarray:
    """NaN for non-finite values (Bokeh's JSON has no inf)."""
    x = np.asarray(x, dtype=float).copy()
    x[~np.isfinite(x)] = np.nan
    return x


class TuningPage:
    """The page of one browser session.

    Parameters
    ----------
    session : TuningSession
        The base scenario and the redraw computation.
    """

    def __init__(self, session: TuningSession) -> None:
        import panel as pn
        from bokeh.models import ColumnDataSource
        from bokeh.plotting import figure

        self.session = session
        d = session.defaults
        values = {"lambda": d.lambda_, "log10_k_c": d.log10_k_c, "a_c_k_c": d.a_c_k_c,
                  "tau_ms": d.tau * 1e3, "noise_milli": d.noise_sigma * 1e3,
                  "mismatch": d.mismatch}
        self.widgets: dict[str, Any] = {}
        for key, (label, lo, hi, step) in SLIDERS.items():
            val = values[key]
            self.widgets[key] = pn.widgets.FloatSlider(
                label=label, start=min(lo, val), end=max(hi, val), step=step, value=val,
                css_classes=[f"rfpt-slider-{key}"], sizing_mode="stretch_width")
        if session.inertia_key is None:
            self.widgets["mismatch"].disabled = True
        self.widgets["variant"] = pn.widgets.Select(
            label="variant", options=list(VARIANTS), value=d.variant,
            sizing_mode="stretch_width")
        self.download = pn.widgets.FileDownload(
            callback=self._toml_file, filename=f"{session.base.name}_tuned.toml",
            label="save scenario", color="primary", sizing_mode="stretch_width")
        self.status = pn.pane.HTML("", sizing_mode="stretch_width")
        self.joint_table = pn.pane.HTML("", sizing_mode="stretch_width")
        self.redraw_ms = math.nan
        self.data: PlotData | None = None
        #: the joint selector of a robot scenario (None for one axis): label -> joint index
        self.joint_select = None
        if session.n_joints > 1:
            self.joint_select = pn.widgets.Select(
                label="joint", options={jn: j for j, jn in enumerate(session.joint_names)},
                value=0, css_classes=["rfpt-joint"], sizing_mode="stretch_width")

        self.src_time = ColumnDataSource({k: [] for k in
                                          ("t", "error", "u", "ddq_des", "ddq_def", "g")})
        self.src_bode = ColumnDataSource({"omega": [], "mag": [], "phase": []})
        opts = {"height": 210, "sizing_mode": "stretch_width", "tools": "pan,box_zoom,reset"}
        f_err = figure(title="tracking error e = q_N − q", x_axis_label="t [s]", **opts)
        f_err.line("t", "error", source=self.src_time, color="#1f77b4")
        f_u = figure(title="control input u (applied)", x_axis_label="t [s]",
                     x_range=f_err.x_range, **opts)
        f_u.line("t", "u", source=self.src_time, color="#2ca02c")
        f_acc = figure(title="q̈_Def (deformed) vs q̈_Des (desired)", x_axis_label="t [s]",
                       x_range=f_err.x_range, **opts)
        f_acc.line("t", "ddq_def", source=self.src_time, color="#d62728", legend_label="q̈_Def")
        f_acc.line("t", "ddq_des", source=self.src_time, color="#000000", legend_label="q̈_Des")
        f_acc.legend.location = "bottom_right"
        f_acc.legend.background_fill_alpha = 0.6
        f_g = figure(title="G′ along the run (eq. 21; |G′| < 1 contracts)",
                     x_axis_label="t [s]", x_range=f_err.x_range, **opts)
        f_g.scatter("t", "g", source=self.src_time, size=2, color="#9467bd")
        f_mag = figure(title="compartment filter (eq. 29, n = 2): |H| [dB]",
                       x_axis_type="log", x_axis_label="ω [rad/s]", **opts)
        f_mag.line("omega", "mag", source=self.src_bode, color="#ff7f0e")
        f_ph = figure(title="phase [deg]", x_axis_type="log", x_axis_label="ω [rad/s]",
                      x_range=f_mag.x_range, **opts)
        f_ph.line("omega", "phase", source=self.src_bode, color="#ff7f0e")
        self.figures = {"error": f_err, "u": f_u, "acc": f_acc, "g_prime": f_g,
                        "bode_magnitude": f_mag, "bode_phase": f_ph}
        self._titles = {k: self.figures[k].title.text for k in ("error", "u", "acc")}

        for key, w in self.widgets.items():
            w.param.watch(self._on_change, "value" if key == "variant" else "value_throttled")
        joint = []
        if self.joint_select is not None:
            self.joint_select.param.watch(self._on_joint, "value")
            joint = [self.joint_select]
        controls = pn.Column(
            pn.pane.Markdown(f"### {session.base.name}\n{session.base.description}"),
            *joint, *self.widgets.values(), self.download, self.status, self.joint_table,
            width=340)
        plots = pn.GridBox(*(pn.pane.Bokeh(f, sizing_mode="stretch_width")
                             for f in self.figures.values()), ncols=2,
                           sizing_mode="stretch_width")
        self.layout = pn.Row(controls, plots, sizing_mode="stretch_width")
        self.update()

    # ---------------------------------------------------------------------------------------
    def settings(self) -> Settings:
        """The current widget values as ``Settings``."""
        w = self.widgets
        return Settings(lambda_=float(w["lambda"].value), log10_k_c=float(w["log10_k_c"].value),
                        a_c_k_c=float(w["a_c_k_c"].value), tau=float(w["tau_ms"].value) * 1e-3,
                        noise_sigma=float(w["noise_milli"].value) * 1e-3,
                        mismatch=float(w["mismatch"].value), variant=str(w["variant"].value))

    @property
    def joint(self) -> int:
        """The joint the time plots show (0 for one axis)."""
        return 0 if self.joint_select is None else int(self.joint_select.value)

    def set(self, key: str, value: Any) -> None:
        """Change one widget as a user would (a slider release, a selection), which redraws
        the page; ``"joint"`` selects a robot's joint by index or label."""
        if key == "joint":
            if self.joint_select is None:
                raise ValueError("joint: the scenario has one axis (no joint selector)")
            names = self.session.joint_names
            j = names.index(value) if isinstance(value, str) and value in names else value
            self.joint_select.value = v.integer("joint", j, ge=0, le=len(names) - 1)
            return
        w = self.widgets[key]
        import param

        if key == "variant":
            w.value = value
            return
        with param.parameterized.batch_call_watchers(w):
            w.value = value
        with param.edit_constant(w):
            w.value_throttled = value

    def _on_change(self, event: Any) -> None:
        self.update()

    def update(self) -> None:
        """Rerun the simulation with the current settings and replace the plotted data."""
        t0 = time.perf_counter()
        try:
            d = self.session.run(self.settings())
        except ValueError as exc:
            self.status.object = (f'<div class="rfpt-status rfpt-error" style="color:#b00">'
                                  f'{str(exc).splitlines()[0]}</div>')
            return
        import panel as pn

        with pn.io.hold():  # one message to the browser for all the changes
            self._show(d, t0)

    def _on_joint(self, event: Any) -> None:
        if self.data is None:
            return
        import panel as pn

        t0 = time.perf_counter()
        with pn.io.hold():
            self._show_joint(self.data)
            self._show_status(self.data, t0)

    def _show_joint(self, d: PlotData) -> None:
        """The selected joint's curves into the time plots."""
        c = d.joint(self.joint)
        self.src_time.data = {"t": d.t, "error": _finite(c["error"]), "u": _finite(c["u"]),
                              "ddq_des": _finite(c["ddq_des"]),
                              "ddq_def": _finite(c["ddq_def"]), "g": _finite(d.g_prime)}
        suffix = f" — {d.joint_names[self.joint]}" if d.n_joints > 1 else ""
        for k, text in self._titles.items():
            self.figures[k].title.text = text + suffix

    def _show(self, d: PlotData, t0: float) -> None:
        self._show_joint(d)
        bode = (d.omega, d.magnitude_db, d.phase_deg)
        if self.data is None or not all(np.array_equal(a, b, equal_nan=True) for a, b in
                                        zip(bode, (self.data.omega, self.data.magnitude_db,
                                                   self.data.phase_deg), strict=True)):
            # only τ changes the filter: the Bode figures are not redrawn otherwise
            self.src_bode.data = {"omega": d.omega, "mag": _finite(d.magnitude_db),
                                  "phase": _finite(d.phase_deg)}
        self.data = d
        self._show_status(d, t0)
        if d.n_joints > 1:
            self.joint_table.object = _joint_table(d)

    def _show_status(self, d: PlotData, t0: float) -> None:
        self.redraw_ms = (time.perf_counter() - t0) * 1e3
        m = d.joint_metrics[self.joint]
        diverged = " — <b>diverged</b>" if d.metrics["diverged"] else ""
        share = (f"{d.share_g_ge_1:.3f}" if math.isfinite(d.share_g_ge_1) else
                 "n/a (the plant has more than two states)" if d.n_joints == 1 else
                 "n/a (a robot: no response slope from the run)")
        which = (f'<span class="rfpt-joint-name">{d.joint_names[self.joint]}</span>: '
                 if d.n_joints > 1 else "")
        worst = (f'<br>worst joint: max |e| {d.metrics["max_error"]:.6g}, steady-state '
                 f'{d.metrics["steady_state_max_error"]:.6g}' if d.n_joints > 1 else "")
        self.status.object = (
            '<div class="rfpt-status">'
            f'{which}max |e| <span class="rfpt-max-error">{m["max_error"]:.6g}</span>, '
            f'steady-state max |e| <span class="rfpt-ss-error">'
            f'{m["steady_state_max_error"]:.6g}</span>, '
            f'rms e {m["rms_error"]:.4g}{diverged}{worst}<br>'
            f'share |G′| ≥ 1: {share}<br>'
            f'redraw <span class="rfpt-redraw-ms">{self.redraw_ms:.1f}</span> ms</div>')

    def _toml_file(self) -> io.BytesIO:
        return io.BytesIO(self.session.toml(self.settings()).encode())

    def servable(self) -> Any:
        """The Panel layout of the page."""
        return self.layout


def _joint_table(d: PlotData) -> str:
    """Every joint's metrics as an HTML table (class ``rfpt-joint-metrics``)."""
    rows = "".join(
        f"<tr><td>{jn}</td><td>{m['max_error']:.4g}</td><td>{m['steady_state_max_error']:.4g}"
        f"</td><td>{m['rms_error']:.4g}</td><td>{m['control_effort']:.4g}</td></tr>"
        for jn, m in zip(d.joint_names, d.joint_metrics, strict=True))
    return ('<table class="rfpt-joint-metrics" style="font-size:85%"><tr><th>joint</th>'
            "<th>max |e|</th><th>steady-state max |e|</th><th>rms e</th><th>rms u</th></tr>"
            f"{rows}</table>")


def build_page(session: TuningSession) -> Any:
    """A fresh page (its Panel layout) for one browser session."""
    return TuningPage(session).servable()

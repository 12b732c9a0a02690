"""The viewer's GUI, one set per browser: views Trial / Knowledge base / Vibration / Gap.

A button group switches the views (viser's tab groups do not tell the server which tab is
open, and each view owns its part of the 3-D scene); the Display folder (body, skeleton,
comfort colours, reset view, legend) and the Export folder serve every view.

Each panel builds its widgets on a client's ``gui`` and reports what the user did through a
small callback; the session (``viewer.app``) turns that into scene updates. Panels show
what the pipeline computed (``posture.comfort``, ``posture.vibration``, ``kb``); they compute
nothing of their own.
"""
from __future__ import annotations

import html
import math
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np
import pandas as pd
import viser
import viser.uplot as uplot

from posture.angle_names import ANGLE_COLUMNS, ANGLE_NAMES
from posture.moment_sense import l5s1_sense
from posture.results import GAP_FOLDER, RESIDUALS
from skeletons.sides import split_side

#: RGB of each verdict, for the manikin's segments
VERDICT_RGB = {"inside": (90, 170, 110), "below": (70, 120, 210), "above": (210, 70, 60), "unknown": (200, 200, 205)}


def plain(text: object) -> str:
    """Text from files (names, paths, messages) made safe for viser's markdown, which renders raw HTML."""
    return html.escape(str(text), quote=False)


def swatch(rgb: tuple[int, int, int], mark: str = "■") -> str:
    """A coloured square for markdown (viser renders inline HTML)."""
    r, g, b = rgb
    return f'<span style="color:rgb({r},{g},{b})">{mark}</span>'


#: what the angle table shows for each comfort verdict (posture.comfort verdicts), in its colour
VERDICT_MARK = {v: f"{swatch(VERDICT_RGB[v])} {word}" for v, word in (
    ("inside", "inside"), ("below", "below"), ("above", "above"), ("unknown", "no range"))}
#: the body the Knowledge-base view's sliders start at: stature m, mass kg, sex
DEFAULT_BODY = (1.75, 75.0, "male")
#: plot colours, cycled over series
PALETTE = ("#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf")


#: how the side suffix reads in the angle table
_SIDE_WORD = {"l": "left", "r": "right"}


def angle_label(name: str) -> str:
    """``knee_l`` -> ``knee, left``; ``trunk_inclination`` -> ``trunk inclination``."""
    part, side = split_side(name)
    return part.replace("_", " ") + (f", {_SIDE_WORD[side]}" if side else "")


def angle_table_markdown(values_deg: Mapping[str, float], verdicts: Mapping[str, str],
                         ranges: Mapping[str, tuple[float, float]] | None = None) -> str:
    """Markdown table of the 20 angles: value and comfort range in degrees, verdict."""
    lines = ["| angle | value (deg) | comfort range (deg) | verdict |", "|:---|---:|:---:|:---|"]
    for name in ANGLE_NAMES:
        v = values_deg.get(name, math.nan)
        verdict = verdicts.get(name, "unknown")
        lo, hi = (ranges or {}).get(name, (math.nan, math.nan))
        rng = f"{lo:.0f}–{hi:.0f}" if math.isfinite(lo) and math.isfinite(hi) else "–"
        measured = v is not None and math.isfinite(v)
        shown = f"{v:.1f}" if measured else "–"
        # an angle with a range but no value was not measured (a joint the fit held: too few markers), not
        # an angle without a comfort range (a walkthrough read "no range" beside a printed range)
        mark = VERDICT_MARK.get(verdict, "·") if measured or rng == "–" else f"{swatch(VERDICT_RGB['unknown'])} not measured"
        lines.append(f"| {angle_label(name)} | {shown} | {rng} | {mark} |")
    return "\n".join(lines)


#: segment that shows each angle's verdict (the distal segment of the joint)
ANGLE_SEGMENT = {
    "neck_flexion": "head", "trunk_inclination": "thorax",
    **{f"{a}_{s}": f"{seg}_{s}" for s in "lr" for a, seg in (
        ("shoulder_flexion", "upper_arm"), ("shoulder_abduction", "upper_arm"), ("elbow", "forearm"),
        ("wrist_flexion", "hand"), ("wrist_deviation", "hand"), ("trunk_thigh", "thigh"),
        ("hip_abduction", "thigh"), ("knee", "shank"), ("ankle", "foot"))},
}
#: when several angles colour one segment, the worst verdict wins
_VERDICT_RANK = {"unknown": 0, "inside": 1, "below": 2, "above": 2}


def segment_colours(verdicts: Mapping[str, str]) -> dict[str, tuple[int, int, int]]:
    """RGB per segment from the comfort verdicts of its angles (segments without one: none)."""
    worst: dict[str, str] = {}
    for angle, verdict in verdicts.items():
        seg = ANGLE_SEGMENT.get(angle)
        if seg and _VERDICT_RANK.get(verdict, 0) > _VERDICT_RANK.get(worst.get(seg, "unknown"), 0):
            worst[seg] = verdict
    return {seg: VERDICT_RGB[v] for seg, v in worst.items()}


def gap_diagnosis_markdown(diagnosis: Mapping[str, Any], top: int = 6) -> str:
    """The verdict and the places of a ``posture gap`` diagnosis (its ``--json`` / diagnosis.json)."""
    v = diagnosis.get("verdict") or {}
    effect = v.get("effect")
    closure = v.get("closure")
    share, unexplained = v.get("explained_share"), (v.get("unexplained") or {}).get("share")
    if effect and isinstance(share, (int, float)):
        # the three-part verdict: what the effect explains, its confidence, what stays unexplained
        place = f" at {plain(v['place'])}" if v.get("place") else ""
        head = (f"**Diagnosis**: **{plain(effect)}**{place} explains {share:.0%} of the closable gap "
                f"({plain(v.get('confidence') or 'partial')} confidence)"
                + (f"; {unexplained:.0%} stays unexplained." if isinstance(unexplained, (int, float)) else "."))
    elif effect:
        head = f"**Diagnosis**: the gap is best explained by **{plain(effect)}**"
        head += f" (held-out closure {closure:.0%})." if isinstance(closure, (int, float)) else "."
    elif v.get("identifiable") is False and v.get("next_measurement"):
        head = f"**Diagnosis**: not identifiable from this data; measure **{plain(v['next_measurement'])}** to separate the candidates."
    else:
        head = "**Diagnosis**: no candidate effect beats the refitted model beyond the noise."
    lines = [head, "", "| where | share of the gap |", "|---|---:|"]
    for w in (diagnosis.get("where") or [])[:top]:
        place = w.get("marker") or w.get("segment") or f"{w.get('output', '')} {w.get('band_hz', '')}".strip()
        lines.append(f"| {plain(place)} | {100 * float(w.get('share', 0.0)):.0f} % |")
    return "\n".join(lines)


def loads_markdown(summary: Mapping[str, Any] | None) -> str:
    """One line of the trial's seated loads from summary.json: the L5/S1 moment with its sense, the shares of body
    weight on the pan, backrest, feet and wheel, the discomfort index and RULA ('' when the summary has none). A
    walkthrough found no torque, force or score anywhere in the viewer."""
    summary = summary or {}
    parts = []
    l5s1 = (summary.get("torques_seated_median_nm") or {}).get("torque_l5s1_nm")
    if l5s1 is not None and math.isfinite(l5s1):  # internal moment, negative = extensor (docs/CONTRACTS.md)
        parts.append(f"L5/S1 moment {l5s1:.1f} N m ({l5s1_sense(l5s1)})")
    shares = {k: v for k, v in (summary.get("contact_shares_seated") or {}).items()
              if k in ("pan", "backrest", "feet", "wheel") and v is not None}
    if shares:
        parts.append("of body weight " + ", ".join(f"{k} {100 * v:.0f} %" for k, v in shares.items()))
    comfort = summary.get("comfort") or {}
    if comfort.get("discomfort_index") is not None:
        parts.append(f"discomfort index {comfort['discomfort_index']:.3f}")
    if comfort.get("rula_grand_score") is not None:
        parts.append(f"RULA {comfort['rula_grand_score']}")
    return ("**Seated medians**: " + "; ".join(parts) + " (torques.csv, contacts.csv, comfort.csv have every frame).") if parts else ""


def gap_markdown(trial: Any, top: int = 8) -> str:
    """Where the fitted model and the measured markers disagree most: the trial's gap diagnosis
    when ``posture gap kinematics --report <trial>/gap`` wrote one (``TrialResult.gap``), and residuals.csv."""
    diagnosis = trial.gap
    text = gap_diagnosis_markdown(diagnosis) + "\n\n" if diagnosis else ""
    r = trial.residuals
    if r is None:
        if RESIDUALS in trial.missing:
            return text + f"{RESIDUALS} is missing: no model-versus-measurement gap to show."
        return text + "No measured markers (a predicted posture): no model-versus-measurement gap to show."
    cols = [c for c in r.columns if c.endswith("_m") and c not in ("rms_m", "max_m")]
    if not cols:
        return text + "residuals.csv has no per-marker columns."
    med = r[cols].median(skipna=True).dropna().sort_values(ascending=False)
    lines = ["**Largest marker residuals** (median over frames, model − measured)", "",
             "| marker | residual (mm) |", "|:---|---:|"]
    lines += [f"| {plain(c[:-2])} | {1e3 * v:.1f} |" for c, v in med.head(top).items()]
    if "rms_m" in r:
        if diagnosis:
            hint = ""
        elif (trial.summary or {}).get("status") == "failed":
            hint = (" The trial failed (its reasons are on the Trial tab): correct what they name before "
                    "diagnosing its gap.")
        else:
            hint = (" For where and why model and measurement differ, run "
                    f"'posture gap kinematics CAPTURE ... --report {plain(Path(trial.folder) / GAP_FOLDER)}'.")
        lines.append(f"\nTrial r.m.s. {1e3 * float(r['rms_m'].median()):.1f} mm (median over frames). "
                     "On the body, a line joins each measured marker to the model's: green under 2 cm, "
                     "orange to 4 cm, red beyond (OpenSim's acceptance)." + hint)
    return text + "\n".join(lines)


#: the status word of a segment the fit held (the Trial status line, the legend)
HELD_WORD = "assumed (held)"


def held_markdown(held_joints: list[str], segments: list[str]) -> str:
    """One line of the Trial status: which segments are assumed, not measured, and how they are drawn
    ('' when none is). A walkthrough: Anto's held legs were drawn like measured ones, with no cue."""
    from .scene import HELD_RGB

    if not segments:
        return ""
    return (f"{swatch(HELD_RGB)} **{HELD_WORD}**: {', '.join(plain(s) for s in segments)} — the fit held "
            f"{', '.join(plain(j) for j in held_joints)} near the neutral posture for lack of markers; drawn grey "
            "and see-through, their angles read 'not measured'.")


def problems_markdown(lines: list[str]) -> str:
    return "\n".join(f"- ⚠ {plain(line)}" for line in lines) if lines else "All result files present."


def replace_uplot(gui: Any, container: Any, old: viser.GuiUplotHandle, data: tuple[np.ndarray, ...],
                  series: tuple[Any, ...], **options: Any) -> viser.GuiUplotHandle:
    """A uPlot with new series in the old one's place (uPlot keeps its series once drawn)."""
    order = old.order
    old.remove()
    with container:
        return gui.add_uplot(data=data, series=series, order=order, scales={"x": uplot.Scale(time=False)}, **options)


class Playback:
    """Play/pause/step through ``n_frames`` at ``rate_hz`` (wall clock), one per browser.

    ``on_frame(i)`` is called for every frame shown; the loop thread runs only while playing
    and is joined by ``close``. ``updates`` counts frames shown while playing (for the rate).
    """

    def __init__(self, n_frames: int, rate_hz: float, on_frame: Callable[[int], None], *, loop: bool = False) -> None:
        self.n_frames, self.rate_hz, self.on_frame, self.loop = n_frames, rate_hz, on_frame, loop
        self.frame = 0
        self.updates = 0
        self.play_seconds = 0.0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    @property
    def playing(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    @property
    def updates_per_s(self) -> float:
        return self.updates / self.play_seconds if self.play_seconds > 0 else 0.0

    def play(self) -> None:
        if self.playing or self.n_frames < 2:
            return
        self._stop.clear()
        self._thread = threading.Thread(target=self._loop, name="posture-playback", daemon=True)
        self._thread.start()

    def pause(self) -> None:
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)
        self._thread = None

    close = pause

    def step(self, delta: int) -> None:
        self.seek(self.frame + delta)

    def seek(self, frame: int) -> None:
        frame = int(min(max(frame, 0), self.n_frames - 1))
        if frame != self.frame:
            self.frame = frame
            self.on_frame(frame)

    def _loop(self) -> None:
        # frames follow the wall clock, so playback keeps the capture rate even when an
        # update is slow (frames are skipped, never slowed down)
        start_frame, t0 = self.frame, time.perf_counter()
        if start_frame >= self.n_frames - 1:
            start_frame = 0
        while not self._stop.is_set():
            ticks = start_frame + int((time.perf_counter() - t0) * self.rate_hz)
            target = ticks % self.n_frames if self.loop else min(ticks, self.n_frames - 1)
            if target != self.frame:
                self.seek(target)
                self.updates += 1
            if not self.loop and target == self.n_frames - 1:
                break
            next_t = t0 + (ticks + 1 - start_frame) / self.rate_hz
            self._stop.wait(max(0.0, next_t - time.perf_counter()))
        self.play_seconds += time.perf_counter() - t0


@dataclass
class TrialPanel:
    """Trial view: trial picker (best first, with quality status), status, play/pause/step/scrub,
    frame counter, angles."""

    trial_names: list[str]
    status: viser.GuiMarkdownHandle
    picker: viser.GuiDropdownHandle | None
    slider: viser.GuiSliderHandle
    counter: viser.GuiMarkdownHandle
    play: viser.GuiButtonHandle
    pause: viser.GuiButtonHandle
    step_back: viser.GuiButtonHandle
    step_fwd: viser.GuiButtonHandle
    table: viser.GuiMarkdownHandle
    plot_group: viser.GuiDropdownHandle
    plot: viser.GuiUplotHandle
    gui: Any
    tab: Any

    @classmethod
    def build(cls, gui: Any, tab: Any, trial_names: list[str]) -> "TrialPanel":
        picker = gui.add_dropdown("Trial", tuple(trial_names), initial_value=trial_names[0]) if len(trial_names) > 1 else None
        status = gui.add_markdown("")
        slider = gui.add_slider("Frame", min=1, max=2, step=1, initial_value=1)  # counted from 1, as the counter
        counter = gui.add_markdown("Frame –")
        play = gui.add_button("Play")
        pause = gui.add_button("Pause")
        step_back = gui.add_button("Step back")
        step_fwd = gui.add_button("Step forward")
        table = gui.add_markdown("")
        groups = tuple(sorted({split_side(name)[0] for name in ANGLE_NAMES},
                              key=lambda g: [n.startswith(g) for n in ANGLE_NAMES].index(True)))
        plot_group = gui.add_dropdown("Plot", groups, initial_value="knee")
        plot = gui.add_uplot(
            data=(np.zeros(2), np.zeros(2)), series=(uplot.Series(label="t (s)"), uplot.Series(label="–")),
            title="Angle over time (deg)", scales={"x": uplot.Scale(time=False)}, aspect=1.6,
        )
        return cls(trial_names, status, picker, slider, counter, play, pause, step_back, step_fwd, table, plot_group,
                   plot, gui, tab)

    def set_length(self, n_frames: int) -> None:
        """A one-frame trial (a static posture, a prediction) has nothing to play: its slider and
        buttons are hidden (a disabled slider still read 1-2, as viser needs max > min)."""
        self.slider.max = max(n_frames, 2)
        for handle in (self.slider, self.play, self.pause, self.step_back, self.step_fwd):
            handle.disabled = n_frames < 2
            handle.visible = n_frames >= 2

    def show_counter(self, frame: int, n_frames: int, rate_hz: float | None, time_s: float | None = None) -> None:
        """``time_s``: the frame's time on the capture's clock (angles.csv), which a cut capture or a C3D
        starts later than 0; else ``frame / rate_hz``."""
        t = f" · t = {(frame / rate_hz if time_s is None else time_s):.2f} s · {rate_hz:g} Hz" if rate_hz else ""
        self.counter.content = f"**Frame {frame + 1} / {n_frames}**{t}"

    def show_plot(self, angles: pd.DataFrame | None) -> None:
        """Plot the chosen angle group (left/right together) over time, degrees."""
        group = self.plot_group.value
        cols = [c for c in ANGLE_COLUMNS if c == f"{group}_deg" or c in (f"{group}_l_deg", f"{group}_r_deg")]
        # uPlot draws nothing for an all-NaN series (an angle the fit could not give): leave it out
        present = [c for c in cols if angles is not None and c in angles and np.isfinite(angles[c]).any()]
        if angles is None or "time_s" not in angles or not present:
            data = (np.arange(2.0), np.zeros(2))
            series = (uplot.Series(label="t (s)"), uplot.Series(label="no values in angles.csv"))
        else:
            data = (angles["time_s"].to_numpy(float),) + tuple(angles[c].to_numpy(float) for c in present)
            series = (uplot.Series(label="t (s)"),) + tuple(
                uplot.Series(label=c, stroke=PALETTE[i % len(PALETTE)], width=2) for i, c in enumerate(present))
        self.plot = replace_uplot(self.gui, self.tab, self.plot, data, series, title="Angle over time (deg)", aspect=1.6)


@dataclass
class KbPanel:
    """Knowledge-base view: stature, mass, sex -> the predicted posture, its uncertainty and flags."""

    stature: viser.GuiSliderHandle
    mass: viser.GuiSliderHandle
    sex: viser.GuiDropdownHandle
    info: viser.GuiMarkdownHandle

    @classmethod
    def build(cls, gui: Any, *, stature_m: float = DEFAULT_BODY[0], mass_kg: float = DEFAULT_BODY[1],
              sex: str = DEFAULT_BODY[2]) -> "KbPanel":
        stature = gui.add_slider("Stature (m)", min=1.40, max=2.10, step=0.01, initial_value=round(stature_m, 2))
        mass = gui.add_slider("Mass (kg)", min=40.0, max=150.0, step=0.5, initial_value=round(mass_kg * 2) / 2)
        sex_dd = gui.add_dropdown("Sex", ("female", "male"), initial_value=sex)
        info = gui.add_markdown("Move a slider to show this body's predicted posture.")
        return cls(stature, mass, sex_dd, info)

    def body(self) -> tuple[float, float, str]:
        return float(self.stature.value), float(self.mass.value), str(self.sex.value)

    def on_change(self, callback: Callable[[float, float, str], None]) -> None:
        for handle in (self.stature, self.mass, self.sex):
            handle.on_update(lambda _: callback(*self.body()))


#: two curves closer than this share of the first's peak are drawn one over the other (the 5-DOF model's torso
#: and lower torso, its two legs: a walkthrough saw 3 of the 5 curves listed)
OVERLAY_SHARE = 0.02
#: line width of a curve another covers, and of the others; dash patterns of the covering curves, px
UNDER_WIDTH, CURVE_WIDTH, OVERLAY_DASHES = 6.0, 2.0, ((7.0, 5.0), (2.0, 4.0), (12.0, 4.0, 2.0, 4.0))


def curve_series(magnitude: np.ndarray, names: list[str]) -> list[Any]:
    """uPlot series of the curves (F, n): a curve that lies on an earlier one is drawn on top of it dashed and
    narrow, the one under it wide, and its label names it ('lower_torso (≈ torso)')."""
    peak = np.maximum(np.nanmax(np.abs(magnitude), axis=0), 1e-12)
    on = {k: next((j for j in range(k) if np.nanmax(np.abs(magnitude[:, k] - magnitude[:, j])) < OVERLAY_SHARE * peak[j]),
                  None) for k in range(len(names))}
    under = {j for j in on.values() if j is not None}
    series, dashes = [], iter(OVERLAY_DASHES * len(names))
    for k, name in enumerate(names):
        style: dict[str, Any] = {"stroke": PALETTE[k % len(PALETTE)], "width": UNDER_WIDTH if k in under else CURVE_WIDTH}
        if on[k] is not None:
            style.update(dash=next(dashes), label=f"{name} (≈ {names[on[k]]})")
        series.append(uplot.Series(**{"label": name, **style}))
    return series


@dataclass
class VibrationPanel:
    """Vibration view: frequency and seat amplitude -> 5-DOF response, transmissibility, ISO label."""

    freq: viser.GuiSliderHandle
    amplitude: viser.GuiSliderHandle
    animate: viser.GuiCheckboxHandle
    info: viser.GuiMarkdownHandle
    plot: viser.GuiUplotHandle
    gui: Any
    tab: Any

    @classmethod
    def build(cls, gui: Any, tab: Any) -> "VibrationPanel":
        freq = gui.add_slider("Frequency (Hz)", min=0.5, max=20.0, step=0.1, initial_value=4.0)
        amplitude = gui.add_slider("Seat r.m.s. (m/s²)", min=0.05, max=3.0, step=0.05, initial_value=0.5)
        animate = gui.add_checkbox("Animate body", initial_value=False)
        info = gui.add_markdown("")
        plot = gui.add_uplot(
            data=(np.zeros(2), np.full(2, np.nan)), series=(uplot.Series(label="f (Hz)"), uplot.Series(label="–")),
            title="Transmissibility |body / seat|", scales={"x": uplot.Scale(time=False)}, aspect=1.4,
        )
        return cls(freq, amplitude, animate, info, plot, gui, tab)

    def show_transmissibility(self, freq_hz: np.ndarray, magnitude: np.ndarray, names: list[str], chosen_hz: float) -> None:
        """Curves (F, n) of |T| and a vertical line at the chosen frequency.

        The line is two extra samples at ``chosen_hz`` (0 and the curves' maximum) on a series
        that is 0 elsewhere: uPlot draws nothing for a series that is mostly NaN.
        """
        i = int(np.searchsorted(freq_hz, chosen_hz))
        at = np.array([np.interp(chosen_hz, freq_hz, magnitude[:, k]) for k in range(magnitude.shape[1])])
        x = np.concatenate([freq_hz[:i], [chosen_hz, chosen_hz], freq_hz[i:]])
        curves = np.concatenate([magnitude[:i], [at, at], magnitude[i:]])
        marker = np.zeros(x.shape)
        marker[i + 1] = float(np.max(magnitude))
        series = [uplot.Series(label="f (Hz)")] + curve_series(magnitude, names)
        series.append(uplot.Series(label=f"{chosen_hz:.1f} Hz", stroke="#000000", width=1.5, dash=(4.0, 3.0)))
        data = (x,) + tuple(curves[:, k] for k in range(curves.shape[1])) + (marker,)
        self.plot = replace_uplot(self.gui, self.tab, self.plot, data, tuple(series),
                                  title="Transmissibility |body / seat|", aspect=1.4)


@dataclass
class ExportPanel:
    """Export buttons: PNG of the view, GLB of the posed manikin (body surface and segments), MP4 of the trial."""

    png: viser.GuiButtonHandle
    glb: viser.GuiButtonHandle
    mp4: viser.GuiButtonHandle
    info: viser.GuiMarkdownHandle

    @classmethod
    def build(cls, gui: Any) -> "ExportPanel":
        return cls(gui.add_button("PNG of the view"),
                   gui.add_button("GLB of the manikin"),
                   gui.add_button("MP4 of the trial"),
                   gui.add_markdown(""))


#: the views of the GUI, each owning its part of the scene (the Gap view shows the trial)
VIEWS = ("Trial", "Knowledge base", "Vibration", "Gap")

def legend_markdown() -> str:
    """What every colour on screen means."""
    from .scene import CONTACT_RGB, FIXTURE_RGB, HELD_RGB, MEASURED_RGB, MODEL_RGB, POINT_STYLE, RESIDUAL_RGB

    good, fair, bad = RESIDUAL_RGB
    return "\n\n".join([
        "**Comfort** (segments, angle table): " + " · ".join(VERDICT_MARK[v] for v in VERDICT_RGB)
        + " (the worst verdict of a segment's angles)",
        f"**{HELD_WORD.capitalize()}** {swatch(HELD_RGB)}: grey and see-through, a segment whose joint the fit held "
        "near the neutral posture for lack of markers (its angles read 'not measured')",
        f"**Markers** (with the skeleton): {swatch(MEASURED_RGB, '●')} measured · {swatch(MODEL_RGB, '●')} model; "
        f"the line between them {swatch(good)} < 2 cm · {swatch(fair)} 2–4 cm · {swatch(bad)} > 4 cm",
        f"**Arrows** {swatch(CONTACT_RGB)}: contact forces, 1 mm per N (the seat's and backrest's arriving at their point, "
        "the feet's leaving it)",
        f"**Seat** {swatch(FIXTURE_RGB)}: the trial's seat.json (for a predicted posture with the package's wheel and "
        "pedals); in the Knowledge-base view the package's wheel and pedals and its seat where the body sits",
        "**Points**: " + " · ".join(f"{swatch(rgb, '●')} {label}" for label, rgb in POINT_STYLE.values())
        + " (H-point: the manikin's mid hip joint centre; eye point: the body's mid-eye)",
    ])


@dataclass
class DisplayPanel:
    """What is drawn, for every view: body surface, skeleton, comfort colours; reset view; legend."""

    body: viser.GuiCheckboxHandle
    skeleton: viser.GuiCheckboxHandle
    comfort: viser.GuiCheckboxHandle
    reset_view: viser.GuiButtonHandle
    note: viser.GuiMarkdownHandle
    legend: viser.GuiMarkdownHandle

    @classmethod
    def build(cls, gui: Any) -> "DisplayPanel":
        body = gui.add_checkbox("Body surface", initial_value=True)
        skeleton = gui.add_checkbox("Skeleton, markers, residuals", initial_value=False)
        comfort = gui.add_checkbox("Comfort colours", initial_value=False)
        reset_view = gui.add_button("Reset view")
        note = gui.add_markdown("")
        with gui.add_folder("Legend", expand_by_default=False):
            legend = gui.add_markdown(legend_markdown())
        return cls(body, skeleton, comfort, reset_view, note, legend)


@dataclass
class Panels:
    """All panels of one browser: the view switch, one folder per view, display and export."""

    view: viser.GuiButtonGroupHandle
    folders: dict[str, Any]
    trial: TrialPanel
    kb: KbPanel
    vibration: VibrationPanel
    gap: viser.GuiMarkdownHandle
    display: DisplayPanel
    export: ExportPanel
    source: viser.GuiMarkdownHandle

    @classmethod
    def build(cls, gui: Any, trial_labels: list[str], source_text: str) -> "Panels":
        source = gui.add_markdown(f"**posture** · {plain(source_text)}")
        view = gui.add_button_group("View", VIEWS)
        folders = {}
        with gui.add_folder("Trial") as folder:
            folders["Trial"] = folder
            trial = TrialPanel.build(gui, folder, trial_labels or ["(no trial)"])
        with gui.add_folder("Knowledge base", visible=False) as folder:
            folders["Knowledge base"] = folder
            kb = KbPanel.build(gui)
        with gui.add_folder("Vibration", visible=False) as folder:
            folders["Vibration"] = folder
            vibration = VibrationPanel.build(gui, folder)
        with gui.add_folder("Gap", visible=False) as folder:
            folders["Gap"] = folder
            gap = gui.add_markdown("")
        with gui.add_folder("Display"):
            display = DisplayPanel.build(gui)
        with gui.add_folder("Export", expand_by_default=False):
            export = ExportPanel.build(gui)
        return cls(view, folders, trial, kb, vibration, gap, display, export, source)

    def show_view(self, name: str) -> None:
        """Only the folder of view ``name`` is shown."""
        for view, folder in self.folders.items():
            if folder.visible != (view == name):
                folder.visible = view == name

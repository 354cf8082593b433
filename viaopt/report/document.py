"""The HTML text of the report: per objective what viaopt did, per motion what changed and why, in numbers.

Every number is taken from the ``optimize`` JSON (the optimizer's verified result) and wrapped as
``<span data-json="path">`` with its path in the JSON (``motions.1.optimized.cycle_energy_J``), so the
table, the explanation, the figure titles and ``viaopt paper`` cannot drift apart unnoticed.
"""

from __future__ import annotations

import difflib
import html

from .numbers import change_percent
from .html import BAR_PARTS, FIGURES, MotionFigures, _holds, _mpl, _svg, path_deviation_m

esc = html.escape

#: what each objective asks, in one paragraph (the written overrides are said per motion)
INTRO = {
    "energy": ("<b>Objective energy</b>: the least grid energy <i>at equal time</i>. The optimized motion may not "
               "take longer than the initial one (t ≤ t<sub>thr</sub>); one that finishes earlier is charged the hold "
               "power P<sub>hold</sub> until t<sub>thr</sub>, so finishing early is never counted as a saving. viaopt "
               "may add via-point motion(s) with <code>C_PTP</code> (approximated, the robot does not stop there) and "
               "lower <code>$VEL_AXIS</code>/<code>$ACC_AXIS</code> for that motion only (restored after it)."),
    "time": ("<b>Objective time</b>: the shortest travel time. viaopt adds via-point motion(s) with <code>C_PTP</code>; "
             "the overrides stay as programmed. The controller cuts each motion's acceleration so that its worst "
             "torque point stays within the motor and gear limits; a via-point through a pose with less inertia or "
             "gravity load lets each part accelerate harder. Energy is a consequence here, not a goal."),
    "time-slowed": ("<b>Objective time-slowed</b>: first the shortest time with via-point(s), then "
                    "<code>$VEL_AXIS</code>/<code>$ACC_AXIS</code> lowered until the motion takes the initial time "
                    "again, compared on energy at equal time: the time won is spent on gentler, cheaper motion."),
    "inertia": ("<b>Objective inertia</b> (§5.2): the via-point's TCP, kept inside a tube around the initial path, "
                "at the pose of least inertia felt at the TCP along the chosen axis (by default the Cartesian "
                "axis of largest TCP travel): a lighter arm for collisions and compliance. Time and energy are "
                "consequences, not goals; the overrides stay as programmed."),
}

#: why a part of the energy changes, in one clause
WHY = {
    "constant_J": "constant losses are paid for every second the motion takes",
    "copper_J": "copper losses grow with the square of the motor torques",
    "friction_J": "friction grows with the joint speeds and the joint-space path length",
    "mechanical_J": "net work on the arm; between the same poses it changes only with what is left for the "
                    "resistor and the hold",
    "brake_resistor_J": "braking energy the other drives cannot use is burnt in the resistor; gentler "
                        "decelerations or braking while another axis still accelerates burn less",
    "stored_J": "energy left in the DC-link capacitor",
    "hold_J": "the robot holds (brakes open) during WAIT SEC",
    "idle_J": "brakes applied",
    "threshold_hold_J": "a motion that finishes before t_thr holds until then",
}

CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;margin:2em auto;max-width:1100px;color:#222;padding:0 1em}
h1{font-size:1.5em} h2{font-size:1.2em;margin-top:2em;border-bottom:1px solid #ddd} h3{font-size:1.05em}
table{border-collapse:collapse;margin:1em 0} td,th{border:1px solid #ccc;padding:4px 8px;text-align:right}
th{background:#f4f4f4} td:first-child,th:first-child{text-align:left}
.good{color:#137333;font-weight:600} .bad{color:#a50e0e}
pre.diff{background:#fafafa;border:1px solid #ddd;padding:8px;overflow-x:auto;font-size:12px}
.add{background:#e6ffec} .del{background:#ffebe9} .hunk{color:#777}
figure{margin:1em 0} figure svg{max-width:100%;height:auto}
.note{color:#555;font-size:0.92em} ul.why li{margin:0.25em 0}
"""


def _get(d: dict, path: str):
    for k in path.split("."):
        d = d[int(k)] if isinstance(d, list) else d[k]
    return d


class _Numbers:
    """Formats numbers of the JSON ``d`` and tags each with its path (``data-json``)."""

    def __init__(self, d: dict):
        self.d = d

    def __call__(self, path: str, fmt: str = ".0f", unit: str = "") -> str:
        try:
            v = _get(self.d, path)
        except (KeyError, IndexError, TypeError):
            return "–"
        if v is None:
            return "–"
        return f"<span data-json='{path}' data-fmt='{fmt}'>{v:{fmt}}</span>{unit}"


def _pct(new, old) -> str:
    return change_percent(new, old) or ""


def _axis(names: list, i: int) -> str:
    return names[i - 1] if i and 0 < i <= len(names) else "–"


def _limit_text(names: list, lim: dict) -> str:
    adapt = "" if lim.get("adaptation") in (None, "none") else f", {lim['adaptation']}"
    return (f"{_axis(names, lim.get('limiting_axis', 0))} ({esc(str(lim.get('limit', '')))}{adapt}; "
            f"peak τ/τ<sub>max</sub> {lim.get('max_torque_ratio', 0.0):.3f})")


def _overrides_text(s: dict, p: str, n: _Numbers, objective: str) -> str:
    v, a = s.get("v_percent"), s.get("a_percent")
    if v is None:
        return "no via-point written"
    if round(v, 1) >= 100.0 and round(a, 1) >= 100.0:
        return "overrides unchanged (v = a = 100 %)"
    return f"v = {n(p + '.v_percent', '.1f', ' %')}, a = {n(p + '.a_percent', '.1f', ' %')} for this motion only"


def _explain(m: MotionFigures, p: str, n: _Numbers, objective: str) -> list[str]:
    """The "what changed and why" list of one motion (``p``: its path in the JSON)."""
    s = m.summary
    i, o = s.get("initial") or {}, s.get("optimized") or {}
    out = ["<h3>What changed and why</h3><ul class='why'>"]
    if s.get("improved"):
        vias = "; ".join("{" + ", ".join(f"{m.axis_names[j]} {n(f'{p}.via_points_deg.{k}.{j}', '.2f')}"
                                         for j in range(len(q))) + "}" for k, q in enumerate(s["via_points_deg"]))
        out.append(f"<li>Written: {len(s['via_points_deg'])} via-point(s) [deg] {vias}; "
                   f"{_overrides_text(s, p, n, objective)}.</li>")
    else:
        out.append(f"<li>Nothing written for this motion: {esc(s.get('message', m.message) or 'no improvement')}.</li>")
    if i and o:
        out.append(f"<li>Travel time {n(p + '.initial.travel_time_s', '.3f')} s → "
                   f"{n(p + '.optimized.travel_time_s', '.3f')} s ({_pct(o['travel_time_s'], i['travel_time_s'])}); "
                   f"t<sub>thr</sub> = {n(p + '.t_thr_s', '.3f')} s.</li>")
        out.append(f"<li>Energy at equal time {n(p + '.initial.cycle_energy_J')} J → "
                   f"{n(p + '.optimized.cycle_energy_J')} J ({_pct(o['cycle_energy_J'], i['cycle_energy_J'])}); "
                   f"the motion alone {n(p + '.initial.energy_J')} J → {n(p + '.optimized.energy_J')} J.</li>")
    li, lo = s.get("limits_initial") or [], s.get("limits_optimized") or []
    if li:
        before = _limit_text(m.axis_names, li[0])
        if len(lo) > 1:
            segs = [f"to via-point {k + 1}" for k in range(len(lo) - 1)] + ["to the target"]
            after = "; ".join(f"{seg}: {_limit_text(m.axis_names, x)}" for seg, x in zip(segs, lo))
        else:
            after = _limit_text(m.axis_names, lo[0]) if lo else "–"
        out.append(f"<li>Limiting axis and limit before: {before}; after: {after}.</li>")
    if s.get("inertia_initial") is not None or s.get("inertia_optimized") is not None:
        io_ = (s.get("inertia_initial"), s.get("inertia_optimized"))
        rel = f" ({_pct(io_[1], io_[0])})" if None not in io_ else ""
        out.append(f"<li>Inertia felt at the TCP {n(p + '.inertia_initial', '.2f')} → "
                   f"{n(p + '.inertia_optimized', '.2f')} (kg, or kg·m² for a joint axis){rel}: initial = at the "
                   f"middle of the straight joint-space line, optimized = at the via-point(s); TCP deviation "
                   f"{n(p + '.tube_distance_m', '.3f')} m inside the tube.</li>")
    bd = s.get("energy_breakdown") or m.breakdown
    if bd:
        ch = sorted(((bd["optimized"].get(k, 0.0) - bd["initial"].get(k, 0.0), k, lab) for k, lab in BAR_PARTS),
                    key=lambda x: -abs(x[0]))
        top = [f"{lab} {dv:+.0f} J ({WHY[k]})" for dv, k, lab in ch[:2] if abs(dv) >= 0.5]
        if top:
            out.append("<li>Where the difference comes from: " + "; ".join(top) + ".</li>")
    out.append("</ul>")
    if bd:
        src = p if s.get("energy_breakdown") else None
        out.append("<table><tr><th>energy part [J]</th><th>initial</th><th>optimized</th><th>Δ</th></tr>")
        for k, lab in BAR_PARTS + (("total_J", "total at equal time"),):
            a, b = bd["initial"].get(k, 0.0), bd["optimized"].get(k, 0.0)
            if k != "total_J" and abs(a) < 0.5 and abs(b) < 0.5:
                continue
            ca = n(f"{src}.energy_breakdown.initial.{k}") if src else f"{a:.0f}"
            cb = n(f"{src}.energy_breakdown.optimized.{k}") if src else f"{b:.0f}"
            out.append(f"<tr><td>{esc(lab)}</td><td>{ca}</td><td>{cb}</td><td>{b - a:+.0f}</td></tr>")
        out.append("</table>")
    return out


def _captions(m: MotionFigures) -> dict[str, str]:
    s = m.summary
    li = (s.get("limits_initial") or [{}])[0]
    holds = _holds(m.initial) + _holds(m.optimized)
    hold_txt = ("Shaded bands are HOLD phases (WAIT SEC: stopped, brakes open), drawn in the colour of their curve."
                if holds else "This motion has no HOLD phase (no WAIT SEC in its window).")
    tube = (f" Grey circles: the tube of radius {m.tube_m:g} m around the initial path, drawn true; it bounds "
            "the via-point's TCP (§5.2), not the whole path.") if m.tube_m else ""
    return {
        "breakdown": "Where the energy at equal time goes, initial vs. optimized: the parts add up exactly to the "
                     "total (grid energy of the motion plus the hold until t_thr). The segment that changes most "
                     "is where the saving comes from.",
        "power": "Grid power (solid) and brake-resistor power (dashed). Where the dashed curve rises the drives "
                 "regenerate more than they use and the resistor burns it: a lower dashed peak means less waste. "
                 + hold_txt,
        "torques": f"Motor torques against their limits (red dotted). The initial motion is limited by "
                   f"{_axis(m.axis_names, li.get('limiting_axis', 0))} ({esc(str(li.get('limit', '–')))}): look for "
                   "the axis touching its limit before and how the via-point moves or lowers that peak.",
        "velocities": "Joint velocities, initial (left) and optimized (right): the via-point reshapes the profiles; "
                      "lowered overrides cap the speeds.",
        "tcp": f"TCP path with equal scales on x, y and z: the optimized path deviates by at most "
               f"{1e3 * path_deviation_m(m):.1f} mm from the initial one. The via-point is not passed (C_PTP "
               f"approximates it).{tube}",
        "robot": "The arm (lines through the joint origins of the URDF's link frames to the TCP) in its start, "
                 "via and end poses, equal scales.",
    }


def _results_rows(motions: list[MotionFigures], paths: dict, n: _Numbers, summary: dict) -> list[str]:
    """The rows of the results table: one per motion, then the program's totals."""
    parts = []
    for m in motions:
        p = paths.get(m.index + 1, "")
        s = m.summary
        i, o = m.figures("initial"), m.figures("optimized")
        vias = "<br>".join("{" + ", ".join(n(f"{p}.via_points_deg.{k}.{j}", ".1f") for j in range(len(v))) + "}"
                           for k, v in enumerate(s.get("via_points_deg") or [])) or "–"
        va = f"{n(p + '.v_percent', '.1f')} / {n(p + '.a_percent', '.1f')}" if s.get("improved") else "–"
        cls = "good" if m.improved else "bad"
        parts.append(f"<tr><td>{m.index + 1} ({m.line})</td><td>{n(p + '.initial.travel_time_s', '.3f')}</td>"
                     f"<td>{n(p + '.optimized.travel_time_s', '.3f')}</td>"
                     f"<td>{_pct(o['travel_time_s'], i['travel_time_s'])}</td>"
                     f"<td>{n(p + '.initial.cycle_energy_J')}</td><td>{n(p + '.optimized.cycle_energy_J')}</td>"
                     f"<td>{_pct(o['cycle_energy_J'], i['cycle_energy_J'])}</td><td>{vias}</td><td>{va}</td>"
                     f"<td class='{cls}'>{'improved' if m.improved else esc(m.message or 'unchanged')}</td></tr>")
    if "initial" in summary and "optimized" in summary:
        parts.append(f"<tr><td>program</td><td>{n('initial.travel_time_s', '.3f')}</td>"
                     f"<td>{n('optimized.travel_time_s', '.3f')}</td><td></td><td>{n('initial.cycle_energy_J')}</td>"
                     f"<td>{n('optimized.cycle_energy_J')}</td><td></td><td></td><td></td><td></td></tr>")
    return parts


def render_report(title: str, summary: dict, motions: list[MotionFigures], krl_before: str, krl_after: str,
                  notes: list[str] = ()) -> str:
    """The report as one HTML string (no external resources); numbers from ``summary`` (the optimize JSON)."""
    plt = _mpl()
    n = _Numbers(summary)
    objective = str(summary.get("objective", ""))
    paths = {x.get("index"): f"motions.{k}" for k, x in enumerate(summary.get("motions", []))}
    parts = [f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{esc(title)}</title>
<style>{CSS}</style></head><body>
<h1>{esc(title)}</h1>
<p>Robot: <b>{esc(str(summary.get('robot', '')))}</b>, objective: <b>{esc(objective)}</b>,
program: <code>{esc(str(summary.get('program', '')))}</code>.</p>
<p class="note">{INTRO.get(objective, '')}</p>
<h2>Results (Table 2/4 form)</h2>
<table><tr><th>motion (line)</th><th>time initial [s]</th><th>time optimized [s]</th><th>Δt</th>
<th>energy at equal time, initial [J]</th><th>optimized [J]</th><th>ΔE</th><th>via-points [deg]</th>
<th>v / a [%]</th><th>result</th></tr>
"""]
    parts += _results_rows(motions, paths, n, summary)
    parts.append("</table><p class='note'>Energies at equal time include the hold energy P_hold (t_thr − t) of a "
                 "motion that finishes early, so finishing early is never counted as a saving; the figure titles "
                 "give the motion's own grid energy beside it. Every optimized figure is the written program's, "
                 "read back and re-evaluated.</p>")
    for note in notes:
        parts.append(f"<p class='note'>{esc(note)}</p>")
    for m in motions:
        p = paths.get(m.index + 1, "")
        parts.append(f"<h2>Motion {m.index + 1} (line {m.line})</h2>")
        parts += _explain(m, p, n, objective)
        caps = _captions(m)
        for name, f in FIGURES:
            if name == "robot" and not m.poses:
                continue
            fig = f(m)
            parts.append(f"<figure id='motion{m.index + 1}-{name}'>{_svg(fig)}"
                         f"<figcaption class='note'>{caps[name]}</figcaption></figure>")
            plt.close(fig)
    diff = difflib.unified_diff(krl_before.splitlines(), krl_after.splitlines(), "initial.src", "optimized.src",
                                lineterm="", n=2)
    lines = []
    for ln in diff:
        cls = "add" if ln.startswith("+") and not ln.startswith("+++") else \
            "del" if ln.startswith("-") and not ln.startswith("---") else "hunk" if ln.startswith("@@") else ""
        lines.append(f"<span class='{cls}'>{esc(ln)}</span>" if cls else esc(ln))
    parts.append("<h2>KRL changes</h2><pre class='diff'>" + ("\n".join(lines) or "no change") + "</pre>")
    parts.append("<p class='note'>Generated by viaopt. All figures are embedded; the file needs no network.</p>"
                 "</body></html>\n")
    return "".join(parts)

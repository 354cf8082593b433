"""A self-contained HTML report of an optimization (figures embedded as SVG), and PNG figures.

The report receives already computed data (docs/architecture.md: ``report`` reads results): per optimized
motion the ``optimize`` JSON's entry (every number the report prints comes from it: the table,
the figure titles, the explanation), the initial and the optimized evaluation (samples, powers) to
draw, the robot limits, TCP paths and arm poses, and the program text before and after.  Figures,
as a robotics engineer reads them:

1. where the energy goes, initial vs. optimized (stacked bars of :func:`viaopt.energy.energy_breakdown`);
2. grid power over time, initial vs. optimized, with the brake-resistor power and the HOLD phases
   shaded (the paper's Fig. 1/4/5);
3. motor torques per axis with their limits (Fig. 11);
4. joint velocities;
5. the TCP path in 3-D, equal axis scales, with the via-point(s) and the tube around the initial path (Fig. 12);
6. the arm in its start, via and end poses (joint origins of the URDF's link frames);

then a results table in the form of Tables 2/4 and the KRL diff of what was inserted.  Numbers
taken from the JSON carry ``data-json="<path>"`` (e.g. ``motions.1.optimized.cycle_energy_J``) so a
test can check each against the JSON.
"""

from __future__ import annotations

import io
from dataclasses import dataclass, field

import numpy as np

from ..energy.breakdown import PARTS

#: the stacked-bar parts of the report: the breakdown's, and the hold until t_thr (energy at equal time)
BAR_PARTS = PARTS + (("threshold_hold_J", "hold until t_thr (finished early)"),)
BAR_COLORS = ("#9e9e9e", "#ff7f0e", "#2ca02c", "#8c564b", "#d62728", "#9467bd", "#1f77b4", "#bcbd22", "#17becf")


@dataclass
class MotionFigures:
    """Data of one optimized motion for the report (SI units; arrays (N,) or (N, n)).

    ``summary`` is the motion's entry of the ``optimize`` JSON (the one source of the report's
    numbers); ``breakdown`` its ``energy_breakdown`` ({initial, optimized} → part → J); ``poses``
    (label, polyline (k, 3) [m]) the arm in its start, via and end poses."""

    index: int
    line: int
    objective: str
    initial: dict  # {t, p_grid, p_r, phase, tau, qd, q_start, q_end, travel_time_s, energy_J, cycle_energy_J}
    optimized: dict
    tau_limit: np.ndarray
    v_limit: np.ndarray
    tcp_initial: np.ndarray
    tcp_optimized: np.ndarray
    via_tcp: np.ndarray
    via_deg: list
    v_percent: float
    a_percent: float
    tube_m: float | None
    improved: bool
    message: str = ""
    axis_names: list = field(default_factory=lambda: [f"A{i + 1}" for i in range(6)])
    summary: dict = field(default_factory=dict)
    breakdown: dict | None = None
    poses: list = field(default_factory=list)

    def figures(self, which: str) -> dict:
        """``initial`` / ``optimized`` numbers of the JSON entry (``{travel_time_s, energy_J, cycle_energy_J}``),
        falling back to the evaluated window when the entry lacks them."""
        return self.summary.get(which) or getattr(self, which)


def _mpl():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams.update({"font.size": 9, "svg.fonttype": "none", "figure.dpi": 100})
    return plt


def _svg(fig) -> str:
    buf = io.StringIO()
    fig.savefig(buf, format="svg", bbox_inches="tight", metadata={"Date": None})
    s = buf.getvalue()
    return s[s.index("<svg"):]


def _holds(d) -> list[tuple[float, float]]:
    """(start, end) [s] of the HOLD phases of an evaluated window."""
    from ..arrays import index_runs

    t = d["t"]
    return [(float(t[i]), float(t[j])) for i, j in index_runs(np.asarray(d["phase"]) == "HOLD") if j > i]


def fig_breakdown(m: MotionFigures):
    """Stacked bars: where the energy at equal time goes, initial vs. optimized [kJ]."""
    plt = _mpl()
    fig, ax = plt.subplots(figsize=(8, 3.4))
    b = m.breakdown or {}
    names = ("initial", "optimized")
    used = [(k, lab, c) for (k, lab), c in zip(BAR_PARTS, BAR_COLORS)
            if any(abs(b.get(n, {}).get(k, 0.0)) >= 0.5 for n in names)]  # parts under 0.5 J are not drawn
    for x, n in enumerate(names):
        pos = neg = 0.0
        for k, lab, c in used:
            v = b.get(n, {}).get(k, 0.0) / 1e3
            base = pos if v >= 0 else neg
            ax.barh(x, v, left=base, color=c, edgecolor="white", label=lab if x == 0 else None)
            if abs(v) > 0.04 * max(b.get(n, {}).get("total_J", 1.0) / 1e3, 1e-9):
                ax.text(base + v / 2, x, f"{v * 1e3:.0f}", ha="center", va="center", fontsize=7, color="white")
            if v >= 0:
                pos += v
            else:
                neg += v
        ax.text(pos, x, f"  {b.get(n, {}).get('total_J', 0.0):.0f} J", va="center", fontsize=8)
    ax.set_yticks([0, 1], names)
    ax.invert_yaxis()
    ax.axvline(0, color="k", lw=0.6)
    ax.set_xlabel("energy at equal time [kJ]")
    ax.set_title(f"Motion {m.index + 1} (line {m.line}): where the energy goes")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.22), ncol=3, fontsize=7, frameon=False)
    ax.grid(axis="x", alpha=0.3)
    ax.margins(x=0.12)
    return fig


def fig_power(m: MotionFigures):
    plt = _mpl()
    fig, ax = plt.subplots(figsize=(8, 3.6))
    shaded = False
    for d, name, c in ((m.initial, "initial", "tab:blue"), (m.optimized, "optimized", "tab:orange")):
        for a, b in _holds(d):
            ax.axvspan(a, b, color=c, alpha=0.12, zorder=0, lw=0,
                       label=None if shaded else "HOLD (stopped, brakes open)")
            shaded = True
        ax.plot(d["t"], d["p_grid"] / 1e3, color=c, lw=1.4, label=f"grid power, {name}")
        ax.plot(d["t"], d["p_r"] / 1e3, color=c, lw=0.9, ls="--", label=f"brake resistor, {name}")
    fi, fo = m.figures("initial"), m.figures("optimized")
    ax.set_xlabel("t [s] (from the start of the motion)")
    ax.set_ylabel("power [kW]")
    ax.set_title(f"Motion {m.index + 1} (line {m.line}): grid power; motion energy {fi['energy_J']:.0f} J → "
                 f"{fo['energy_J']:.0f} J, at equal time {fi['cycle_energy_J']:.0f} J → {fo['cycle_energy_J']:.0f} J",
                 fontsize=8.5)
    # below the axes: the legend hides no curve (the optimized brake-resistor peak included)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=3, fontsize=7.5, frameon=False)
    ax.grid(alpha=0.3)
    return fig


def fig_torques(m: MotionFigures):
    plt = _mpl()
    n = m.tau_limit.size
    fig, axes = plt.subplots(2, (n + 1) // 2, figsize=(10, 4.6), sharex=True)
    for i, ax in enumerate(np.ravel(axes)[:n]):
        ax.plot(m.initial["t"], m.initial["tau"][:, i], lw=1.1, label="initial")
        ax.plot(m.optimized["t"], m.optimized["tau"][:, i], lw=1.1, label="optimized")
        lim = m.tau_limit[i]
        ax.axhline(lim, color="r", lw=0.8, ls=":", label="motor limit")
        ax.axhline(-lim, color="r", lw=0.8, ls=":")
        ax.set_title(f"{m.axis_names[i]} motor torque [N·m]", fontsize=8)
        ax.grid(alpha=0.3)
    handles, labels = np.ravel(axes)[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=8, frameon=False, bbox_to_anchor=(0.5, -0.04))
    for ax in np.ravel(axes)[-((n + 1) // 2):]:
        ax.set_xlabel("t [s]")
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    return fig


def fig_velocities(m: MotionFigures):
    plt = _mpl()
    fig, ax = plt.subplots(1, 2, figsize=(10, 3), sharey=True)
    for a, d, name in ((ax[0], m.initial, "initial"), (ax[1], m.optimized, "optimized")):
        for i in range(d["qd"].shape[1]):
            a.plot(d["t"], np.degrees(d["qd"][:, i]), lw=1.0, label=m.axis_names[i])
        a.set_title(f"joint velocities, {name} [°/s]")
        a.set_xlabel("t [s]")
        a.grid(alpha=0.3)
    handles, labels = ax[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize=7, frameon=False)
    fig.tight_layout()
    return fig


def _tube_circles(a: np.ndarray, r: float, count: int = 7) -> list[np.ndarray]:
    """Circles of radius r [m] normal to the path a (N, 3) at ``count`` points along it."""
    out = []
    keep = np.concatenate([[True], np.linalg.norm(np.diff(a, axis=0), axis=1) > 1e-9])
    a = a[keep]  # a hold leaves repeated points: no tangent there
    if len(a) < 2:
        return out
    for k in np.linspace(0, len(a) - 1, count).astype(int):
        th = np.linspace(0, 2 * np.pi, 48)
        tang = a[min(k + 1, len(a) - 1)] - a[max(k - 1, 0)]
        tang = tang / (np.linalg.norm(tang) + 1e-12)
        e1 = np.cross(tang, [0, 0, 1.0])
        if np.linalg.norm(e1) < 1e-6:
            e1 = np.cross(tang, [1.0, 0, 0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(tang, e1)
        out.append(a[k] + r * (np.cos(th)[:, None] * e1 + np.sin(th)[:, None] * e2))
    return out


def equal_limits(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Centre (3,) and half-width [m] of the cube that holds every point (M, 3): equal scales on x, y, z."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    return 0.5 * (lo + hi), max(0.5 * float(np.max(hi - lo)), 1e-3)


def _equal_3d(ax, points: np.ndarray) -> None:
    c, h = equal_limits(points)
    ax.set_xlim(c[0] - h, c[0] + h)
    ax.set_ylim(c[1] - h, c[1] + h)
    ax.set_zlim(c[2] - h, c[2] + h)
    ax.set_box_aspect((1, 1, 1))


def path_deviation_m(m: MotionFigures) -> float:
    """Largest distance of the optimized TCP path from the initial one [m]: of every point of the
    optimized path to the initial path as a polyline (its nearest segment, not its nearest point, so
    that the same path sampled elsewhere deviates by nothing)."""
    return polyline_distance(m.tcp_optimized, m.tcp_initial)


def polyline_distance(points: np.ndarray, line: np.ndarray) -> float:
    """The largest distance [m] of ``points`` (N, 3) from the polyline ``line`` (M, 3) (0 without points)."""
    b, a = np.asarray(points, float), np.asarray(line, float)
    if not len(a) or not len(b):
        return 0.0
    if len(a) == 1:
        return float(np.linalg.norm(b - a[0], axis=1).max())
    p0, d = a[:-1], np.diff(a, axis=0)  # segments (M−1, 3)
    dd = np.einsum("ij,ij->i", d, d)
    rel = b[:, None, :] - p0[None, :, :]  # (N, M−1, 3)
    with np.errstate(invalid="ignore", divide="ignore"):
        u = np.where(dd > 0.0, np.einsum("nij,ij->ni", rel, d) / dd, 0.0)
    u = np.clip(u, 0.0, 1.0)
    gap = rel - u[:, :, None] * d[None, :, :]
    return float(np.sqrt(np.einsum("nij,nij->ni", gap, gap).min(axis=1)).max())


def fig_tcp(m: MotionFigures):
    plt = _mpl()
    fig = plt.figure(figsize=(6, 5.2))
    ax = fig.add_subplot(projection="3d")
    a, b = m.tcp_initial, m.tcp_optimized
    ax.plot(a[:, 0], a[:, 1], a[:, 2], lw=1.5, label="initial TCP path")
    ax.plot(b[:, 0], b[:, 1], b[:, 2], lw=1.5, ls="--", label="optimized TCP path")
    pts = [a, b]
    if m.via_tcp.size:
        v = np.atleast_2d(m.via_tcp)
        ax.scatter(v[:, 0], v[:, 1], v[:, 2], color="k", s=25, label="via-point (not passed: C_PTP)")
        pts.append(v)
    if m.tube_m:
        for k, c in enumerate(_tube_circles(a, m.tube_m)):
            ax.plot(c[:, 0], c[:, 1], c[:, 2], color="0.6", lw=0.6, label="tube" if k == 0 else None)
            pts.append(c)
    _equal_3d(ax, np.vstack(pts))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    fig.legend(fontsize=7, loc="lower center", ncol=2, frameon=False)
    ax.set_title(("TCP path, equal scales" + (f", tube r = {m.tube_m:g} m" if m.tube_m else "")
                  + f"\nlargest deviation {1e3 * path_deviation_m(m):.1f} mm"), fontsize=9)
    return fig


def fig_robot(m: MotionFigures):
    """The arm (base, joint origins, TCP) in its start, via and end poses, equal scales."""
    plt = _mpl()
    fig = plt.figure(figsize=(6, 5.2))
    ax = fig.add_subplot(projection="3d")
    colors = {"start": "tab:blue", "end": "tab:green"}
    pts = [m.tcp_initial, m.tcp_optimized]
    for label, p in m.poses:
        c = colors.get(label, "k")
        ax.plot(p[:, 0], p[:, 1], p[:, 2], "-o", color=c, lw=2.2, ms=3, label=f"{label} pose")
        pts.append(p)
    ax.plot(m.tcp_optimized[:, 0], m.tcp_optimized[:, 1], m.tcp_optimized[:, 2], color="tab:orange", lw=1,
            label="optimized TCP path")
    _equal_3d(ax, np.vstack(pts))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    fig.legend(fontsize=7, loc="lower center", ncol=4, frameon=False)
    ax.set_title("the arm in its start, via and end poses (joint origins, TCP)", fontsize=9)
    return fig


FIGURES = (("breakdown", fig_breakdown), ("power", fig_power), ("torques", fig_torques),
           ("velocities", fig_velocities), ("tcp", fig_tcp), ("robot", fig_robot))


def figure_pngs(motions: list[MotionFigures]) -> dict[str, bytes]:
    """PNG bytes of every figure, keyed ``motion<I>_<figure>.png``."""
    plt = _mpl()
    out = {}
    for m in motions:
        for name, f in FIGURES:
            if name == "robot" and not m.poses:
                continue
            fig = f(m)
            buf = io.BytesIO()
            fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
            plt.close(fig)
            out[f"motion{m.index + 1}_{name}.png"] = buf.getvalue()
    return out

"""Matplotlib figures of the paper.

Figures 4 (stick figures), 5 (one joint over p), 6 (p1-interpolations), 7 (a push,
``figure_push``) and 8 (the hole, ``figure_hole``).

Functions take library objects and write PNG files; the Agg backend is used so that they
run headless.  Figures 4-6 return the path written; ``figure_push`` and ``figure_hole``
return the (closed) ``matplotlib.figure.Figure`` so that callers and tests can inspect it.
Each PNG records what made it in its metadata (text key ``provenance``, JSON: the
``provenance`` argument, by default ``provenance.provenance`` of the objects drawn), which
``python -m planar_biped.provenance show FILE.png`` prints.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker  # noqa: E402
import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402

from ..config import DEFAULT, Config  # noqa: E402
from ..errors import ParameterError  # noqa: E402
from ..experiments.analysis import commanded, tracking_error  # noqa: E402
from ..model.biped import Biped  # noqa: E402
from ..model.coordinates import Q1_NAMES, other_side  # noqa: E402
from ..provenance import png_metadata  # noqa: E402
from ..provenance import provenance as make_provenance  # noqa: E402
from ..reference.family import Family  # noqa: E402

_JOINT_LABELS = ("stance ankle", "stance knee", "stance hip", "swing hip", "swing knee")


def stick_points(biped: Biped, q1: np.ndarray, x_sole: float = 0.0, side: str = "left") -> dict[str, np.ndarray]:
    """World (x, z) [m] of the joints, trunk COM and feet for a single-support pose."""
    q, _ = biped.full_state(side, x_sole, q1)
    model, data = biped.full, biped.full_data
    pin.framesForwardKinematics(model, data, q)
    swing = other_side(side)
    out = {}
    spec = biped.spec
    for role, s in (("stance", side), ("swing", swing)):
        for part in ("hip", "knee", "ankle"):
            out[f"{role}_{part}"] = data.oMi[model.getJointId(spec.joint(s, part))].translation[[0, 2]].copy()
        for part in ("heel", "toe"):
            out[f"{role}_{part}"] = data.oMf[model.getFrameId(spec.foot_frame(s, part))].translation[[0, 2]].copy()
    com = q[:2] + np.array([[np.cos(q[2]), np.sin(q[2])], [-np.sin(q[2]), np.cos(q[2])]]) @ \
        model.inertias[1].lever[[0, 2]]
    out["trunk_com"] = com
    return out


def _draw(ax, pts: dict[str, np.ndarray], color, alpha: float = 1.0, lw: float = 1.5) -> None:
    for role, c in (("stance", color), ("swing", color)):
        chain = np.array([pts[f"{role}_hip"], pts[f"{role}_knee"], pts[f"{role}_ankle"]])
        ax.plot(chain[:, 0], chain[:, 1], "-", color=c, alpha=alpha, lw=lw if role == "stance" else lw * 0.7)
        foot = np.array([pts[f"{role}_heel"], pts[f"{role}_toe"]])
        ax.plot(foot[:, 0], foot[:, 1], "-", color=c, alpha=alpha * 0.6, lw=lw * 0.7)
    trunk = np.array([pts["stance_hip"], pts["trunk_com"]])
    ax.plot(trunk[:, 0], trunk[:, 1], "-", color=color, alpha=alpha, lw=lw * 1.6)
    ax.plot(*pts["trunk_com"], "o", color=color, alpha=alpha, ms=3)


def figure4(biped: Biped, family: Family, path: str | Path, frames: int = 9,
            provenance: Mapping[str, Any] | None = None) -> Path:
    """Stick figures of the preferred gait (top) and of the family's mid-step poses (bottom).

    ``provenance`` is recorded in the PNG (default: that of ``biped`` and ``family``).
    """
    fig = plt.figure(figsize=(9, 8.2))
    gs = fig.add_gridspec(2, 1, height_ratios=[1.0, 1.25])
    ax1, ax2 = fig.add_subplot(gs[0]), fig.add_subplot(gs[1])
    g = family.gaits[0]
    cmap = plt.get_cmap("viridis")
    for i, t in enumerate(np.linspace(0.0, g.duration, frames)):
        _draw(ax1, stick_points(biped, g.q(t)), cmap(i / (frames - 1)))
    ax1.axhline(0.0, color="k", lw=0.8)
    ax1.set_title(f"(a) preferred gait: p1* = {g.step_length:.3f} m, T* = {g.duration:.3f} s (paper 0.462 m, 0.462 s)\n"
                  f"{frames} poses, colour from time 0 (dark) to T* (yellow); thick: stance leg", fontsize=10)
    ax1.set_aspect("equal")
    ax1.set_xlabel("x [m] (stance sole at 0)")
    ax1.set_ylabel("z [m]")
    # Two rows of drawings: one row of nine at the same scale would be a thin strip.
    lengths = sorted(x.step_length for x in family.gaits)
    per_row = (len(lengths) + 1) // 2
    dx, dz = 0.95, 1.45  # [m] between drawings, between rows
    for n, L in enumerate(lengths):
        x0, z0 = dx * (n % per_row), -dz * (n // per_row)
        c = cmap(n / (len(lengths) - 1))
        for t, alpha in ((family.T_star / 2, 0.35), (family.T_star, 1.0)):
            pts = stick_points(biped, family.positions(L, t), x_sole=x0)
            _draw(ax2, {k: v + np.array([0.0, z0]) for k, v in pts.items()}, c, alpha=alpha)
        ax2.plot([x0 - 0.25, x0 + 0.7], [z0, z0], color="k", lw=0.8)
        star = "\n(= p1*)" if abs(L - family.p1_star) < 1e-9 else ""
        ax2.text(x0 + 0.22, z0 - 0.1, f"p1 = {L:.3f} m{star}", ha="center", va="top", fontsize=9)
    # Scale bar in the free slot of the second row (the axes carry no ticks).
    xs = dx * (per_row - 1)
    ax2.plot([xs - 0.05, xs + 0.45], [-dz + 0.45] * 2, color="k", lw=2)
    ax2.text(xs + 0.2, -dz + 0.4, "0.5 m", ha="center", va="top", fontsize=9)
    ax2.set_title("(b) family q1d(p1, p2) at p2 = T*/2 (faded) and p2 = T* (touchdown), for the nine step lengths",
                  fontsize=10)
    ax2.set_aspect("equal")
    ax2.set_xlim(-0.35, dx * (per_row - 1) + 0.8)
    ax2.set_ylim(-dz - 0.4, 1.15)
    ax2.set_xticks([])
    ax2.set_yticks([])
    for spine in ax2.spines.values():
        spine.set_visible(False)
    fig.tight_layout()
    return _save(fig, path, provenance or make_provenance(None, biped, family))


def figure5(family: Family, path: str | Path, joint: int = 2, provenance: Mapping[str, Any] | None = None) -> Path:
    """One joint's reference q1d over (p1, p2), as filled contours (``provenance``: as ``figure4``)."""
    p1 = np.linspace(*family.domain[0], 71)
    p2 = np.linspace(0.0, family.T_star, 71)
    Q = np.array([family.positions(a, p2)[:, joint] for a in p1])
    fig, ax = plt.subplots(figsize=(7, 5))
    cs = ax.contourf(p2, p1, Q, levels=20, cmap="coolwarm")
    ax.contour(p2, p1, Q, levels=20, colors="k", linewidths=0.3)
    fig.colorbar(cs, ax=ax, label=f"{_JOINT_LABELS[joint]} q [rad]")
    for g in family.gaits:
        ax.axhline(g.step_length, color="k", lw=0.6, ls="--")
    ax.axhline(family.p1_star, color="k", lw=1.5)
    ax.set_xlabel("virtual time p2 [s]")
    ax.set_ylabel("step length p1 [m]")
    ax.set_title(f"Fig. 5: {_JOINT_LABELS[joint]} over (p1, p2); dashed: the nine gaits, solid: p1*")
    fig.tight_layout()
    return _save(fig, path, provenance or make_provenance(None, family=family))


def figure6(biped: Biped, family: Family, path: str | Path, provenance: Mapping[str, Any] | None = None) -> Path:
    """Mid-step and end positions, start and end velocities vs p1: polynomials and the nine gaits.

    ``provenance``: as ``figure4``.
    """
    p1 = np.linspace(*family.domain[0], 101)
    T = family.T_star
    L = np.array([g.step_length for g in family.gaits])
    panels = [
        ("positions at p2 = T*/2 [rad]", lambda a: family.positions(a, T / 2), lambda g: g.q(T / 2)),
        ("positions at p2 = T* [rad]", lambda a: family.positions(a, T), lambda g: g.q(T)),
        ("velocities at p2 = T* [rad/s]", lambda a: family.velocities(a, T), lambda g: g.dq(T)),
        ("velocities at p2 = 0 [rad/s] (impact law, then fit)", lambda a: family.velocities(a, 0.0),
         lambda g: g.dq(0.0)),
    ]
    fig, axes = plt.subplots(2, 2, figsize=(11, 8), sharex=True)
    colors = plt.get_cmap("tab10")
    for ax, (title, curve, point) in zip(axes.ravel(), panels, strict=True):
        C = np.array([curve(a) for a in p1])
        P = np.array([point(g) for g in family.gaits])
        for j in range(len(Q1_NAMES)):
            ax.plot(p1, C[:, j], color=colors(j), label=_JOINT_LABELS[j])
            ax.plot(L, P[:, j], "o", color=colors(j), ms=4)
        ax.axvline(family.p1_star, color="k", lw=0.8, ls=":")
        ax.set_title(title, fontsize=10)
        ax.set_ylabel(title.split(" at ")[0] + (" [rad]" if "positions" in title else " [rad/s]"))
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("step length p1 [m]")
    axes[0, 0].legend(fontsize=8)
    fig.suptitle("Fig. 6: 4th-degree polynomials of p1 (lines, exact at p1*: dotted) and the nine optimal gaits (dots)")
    fig.tight_layout()
    return _save(fig, path, provenance or make_provenance(None, biped, family))


def save_gait_figures(biped: Biped, family: Family, directory: str | Path,
                      provenance: Mapping[str, Any] | None = None) -> list[Path]:
    """Write figures 4, 5 and 6 into ``directory``, each recording ``provenance``; return their paths."""
    d = Path(directory)
    record = provenance or make_provenance(None, biped, family)
    return [figure4(biped, family, d / "fig4_gaits.png", provenance=record),
            figure5(family, d / "fig5_joint_surface.png", provenance=record),
            figure6(biped, family, d / "fig6_interpolation.png", provenance=record)]


# -- figures 7 and 8: one experiment over time ------------------------------------------------
#: Floor of the log-scale tracking-error axis [rad]: the nominal walk tracks to about 1e-6 rad,
#: but starts at round-off (1e-14), which would stretch the axis over useless decades.
_ERR_FLOOR = 1e-8
_ALT = "tab:red"  # colour of the comparison run in figure 8
_PANEL_TITLES = ("(a) centre of pressure under the stance foot", "(b) walking parameter p1 (step length)",
                 "(c) walking parameter p2_dot (pace of the virtual time)", "(d) tracking error")


def _check_log(result, what: str):
    log = getattr(result, "log", None)
    if log is None:
        raise ParameterError(f"{what} has no simulation log: run it with keep_log=True to plot it")
    return log


def _experiment_panels(biped: Biped, family: Family, log, title: str, config: Config, sim_label: str):
    """The four stacked panels shared by figures 7 and 8, drawn for ``log``.

    Returns:
        (fig, axes): ``axes`` = (CoP [m], p1 [m], p2_dot [-], tracking error [rad]), sharing
        the time axis [s].  Legends are left to the caller, which may still add artists.
    """
    fig, axes = plt.subplots(4, 1, figsize=(8, 9.2), sharex=True,
                             gridspec_kw={"height_ratios": [1.25, 1, 1, 1.1]})
    ax_cop, ax_p1, ax_pace, ax_err = axes
    t = log.t
    wrench, _ = commanded(log)
    fn = wrench[:, 1]
    cop_cmd = np.where(fn > 0, -wrench[:, 2] / np.where(fn > 0, fn, 1.0), np.nan)
    heel, toe, margin = biped.foot.heel_x, biped.foot.toe_x, config.control.cop_margin
    ax_cop.axhspan(heel + margin, toe - margin, color="tab:green", alpha=0.08, lw=0)
    for y in (heel, toe):
        ax_cop.axhline(y, color="k", lw=1.2)
    for y in (heel + margin, toe - margin):
        ax_cop.axhline(y, color="tab:green", lw=1.0, ls="--")
    # Commanded and simulated CoP coincide except during a push: a wide pale line under a thin
    # dark one keeps both visible.
    ax_cop.plot(t, cop_cmd, color="tab:blue", lw=3.0, alpha=0.7, label="commanded")
    ax_cop.plot(t, log.cop, color="k", lw=0.7, label=sim_label)
    # Name the edges in the margin rather than the legend: they are the point of the panel.
    for y, name in ((toe, "toe"), (heel, "heel")):
        ax_cop.text(1.005, y, name, transform=ax_cop.get_yaxis_transform(), va="center", fontsize=8)
    ax_cop.plot([], [], color="tab:green", lw=1.0, ls="--", label=f"{margin * 100:.0f} cm margin (QP bound)")
    ax_cop.set_ylim(heel - 0.035, toe + 0.035)
    ax_cop.set_ylabel("CoP x from ankle [m]")

    p, dp = log.controller["p"], log.controller["dp"]
    ax_p1.plot(t, p[:, 0], color="tab:blue", lw=1.6, label="p1")
    ax_p1.axhline(family.p1_star, color="k", lw=1.0, ls="--", label=f"p1* = {family.p1_star:.4f} m")
    steps = [(e.t, e.info["step"]) for e in log.touchdowns() if "step" in e.info]
    if steps:
        ts, ls = np.array(steps).T
        ax_p1.plot(ts, ls, "x", color="tab:purple", ms=6, mew=1.5, label="step length taken (at touchdown)")
    ax_p1.set_ylabel("step length p1 [m]")

    ax_pace.plot(t, dp[:, 1], color="tab:blue", lw=1.6, label="p2_dot")
    ax_pace.axhline(1.0, color="k", lw=1.0, ls="--", label="nominal pace 1")
    ax_pace.set_ylabel("pace p2_dot [-]")

    ax_err.semilogy(t, np.maximum(tracking_error(log, family), _ERR_FLOOR), color="tab:blue", lw=1.2)
    ax_err.set_ylabel(f"max_i |q1 - q1d(p)| [rad]\n(log scale, floor {_ERR_FLOOR:.0e})")
    ax_err.set_xlabel("time t [s]")

    for ax, name in zip(axes, _PANEL_TITLES, strict=True):
        for e in log.touchdowns():
            ax.axvline(e.t, color="0.45", lw=0.6, zorder=0)
        ax.grid(alpha=0.25)
        ax.set_title(name, fontsize=9, loc="left")
    ax_cop.plot([], [], color="0.45", lw=0.6, label="touchdowns")
    # A little room on the right so the last touchdown's marker is not cut.
    ax_cop.set_xlim(t[0], t[-1] + 0.015 * (t[-1] - t[0]))
    fig.suptitle(title, fontsize=11)
    return fig, axes


def _finish(fig, axes, path: str | Path, err_top: float, provenance: Mapping[str, Any], loc: str = "upper right"):
    """Legends, error-axis limits, layout; save and close. Returns the figure."""
    # Panel (a) is free in its middle-left (the CoP stays near the heel in nominal walking):
    # it carries the entries shared by all panels (touchdowns, push or switch markers).
    axes[0].legend(fontsize=8, loc="center left", ncol=3, framealpha=0.9)
    for ax in axes[1:3]:
        ax.legend(fontsize=8, loc=loc, framealpha=0.9)
    axes[3].set_ylim(_ERR_FLOOR / 2, 2.0 * err_top)
    if axes[3].get_legend_handles_labels()[0]:
        axes[3].legend(fontsize=8, loc="lower right", framealpha=0.9)
    fig.tight_layout()
    _save(fig, path, provenance)
    return fig


def _push_interval(log) -> tuple[float, float] | None:
    """[start, end] [s] of the ticks during which a push acted, or None."""
    on = np.nonzero(np.any(log.push != 0.0, axis=1))[0]
    if len(on) == 0:
        return None
    dt = float(np.median(np.diff(log.t))) if len(log.t) > 1 else 0.0
    return float(log.t[on[0]]), float(log.t[on[-1]] + dt)


def figure_push(biped: Biped, family: Family, result, path: str | Path, config: Config = DEFAULT,
                title: str | None = None, provenance: Mapping[str, Any] | None = None):
    """Figure 7: CoP, p1, p2_dot and tracking error around a push.

    Args:
        biped: the robot the run used.
        family: the reference family the run used.
        result: an ``experiments.PushResult`` with its log (``keep_log=True``).
        path: PNG file to write; parent directories are created.
        config: supplies the QP's CoP margin [m] drawn in panel (a).
        title: overrides the figure's title (e.g. to say a smaller force replaced 600 N).
        provenance: what made the run, recorded in the PNG (default: that of ``config``,
            ``biped`` and ``family``).

    Returns:
        The ``matplotlib.figure.Figure``, already saved and closed.

    Raises:
        ParameterError: ``result`` has no log.
    """
    log = _check_log(result, "the push result")
    verdict = "recovered" if result.recovered else f"NOT recovered ({result.reason})"
    if title is None:
        title = (f"Fig. 7: {result.force:.0f} N {result.direction} push on the trunk for {result.duration:.3f} s "
                 f"({result.impulse:.1f} N s), strategy '{result.strategy}': {verdict}")
    fig, axes = _experiment_panels(biped, family, log, title, config, "simulated (push included)")
    span = _push_interval(log)
    if span is not None:
        for ax in axes:
            ax.axvspan(*span, color="tab:orange", alpha=0.3, lw=0, label="push" if ax is axes[0] else None)
    return _finish(fig, axes, path, float(np.max(tracking_error(log, family))),
                   provenance or make_provenance(config, biped, family))


def figure_hole(biped: Biped, family: Family, result, path: str | Path, instant=None, config: Config = DEFAULT,
                title: str | None = None, provenance: Mapping[str, Any] | None = None):
    """Figure 8: CoP, p1, p2_dot and tracking error when the step must lengthen to avoid a hole.

    Args:
        biped: the robot the run used.
        family: the reference family the run used.
        result: an ``experiments.HoleResult`` of the paper's choice, ``mode='reference'``: the
            reference of (16) moves to ``p1_target``.
        path: PNG file to write; parent directories are created.
        instant: optional ``experiments.HoleResult`` of the ``mode='instant'`` run (p1 itself
            switched); its p1, pace and tracking error are overlaid in red for comparison.
        config: supplies the QP's CoP margin [m] drawn in panel (a).
        title: overrides the figure's title.
        provenance: as ``figure_push``.

    Returns:
        The ``matplotlib.figure.Figure``, already saved and closed.

    Raises:
        ParameterError: ``result`` (or ``instant``) has no log.
    """
    log = _check_log(result, "the hole result")
    if title is None:
        title = (f"Fig. 8: hole ahead, step lengthened by {result.delta * 100:+.0f} cm from the start of the 3rd step\n"
                 f"blue: reference of (16) moved to p1 = {result.p1_target:.4f} m"
                 + ("; red: p1 itself switched at once" if instant is not None else ""))
    fig, axes = _experiment_panels(biped, family, log, title, config, "simulated")
    ax_cop, ax_p1, ax_pace, ax_err = axes
    ax_p1.axhline(result.p1_target, color="tab:green", lw=1.2, ls="--", label=f"p1 target = {result.p1_target:.4f} m")
    for ax in axes:
        ax.axvline(result.switch_time, color="tab:green", lw=1.2, ls=":",
                   label="reference switched" if ax is ax_cop else None)
    err_top = float(np.max(tracking_error(log, family)))
    if instant is not None:
        ilog = _check_log(instant, "the instant-switch result")
        ierr = tracking_error(ilog, family)
        ax_p1.plot(ilog.t, ilog.controller["p"][:, 0], color=_ALT, lw=1.0, label="p1, instant switch")
        ax_pace.plot(ilog.t, ilog.controller["dp"][:, 1], color=_ALT, lw=1.0, label="p2_dot, instant switch")
        # Under the reference run's line: after a few steps the two runs coincide.
        ax_err.semilogy(ilog.t, np.maximum(ierr, _ERR_FLOOR), color=_ALT, lw=1.0, zorder=1,
                        label="instant switch of p1")
        ax_err.plot([], [], color="tab:blue", lw=1.2, label="reference of (16) moved")
        err_top = max(err_top, float(np.max(ierr)))
        ax_p1.set_xlim(min(log.t[0], ilog.t[0]), max(log.t[-1], ilog.t[-1]) * 1.015)
    return _finish(fig, axes, path, err_top, provenance or make_provenance(config, biped, family),
                   loc="center right")


def _save(fig, path: str | Path, provenance: Mapping[str, Any]) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, metadata=png_metadata(provenance))
    plt.close(fig)
    return path


def direction_label(angle: float) -> str:
    """'forward (0 deg)', 'backward (180 deg)', or 'at 30 deg' [deg from forward, counter-clockwise seen from -y]."""
    names = {0.0: "forward", 180.0: "backward", 90.0: "upward", -90.0: "downward"}
    return f"{names[angle]} ({angle:g} deg)" if angle in names else f"at {angle:g} deg from forward"


def figure_robustness(result, path: str | Path, paper: dict[str, float] | None = None,
                      provenance: Mapping[str, Any] | None = None):
    """The robustness map: maximum recoverable push against the push's phase in the step.

    One panel per direction, one line per strategy; the right axis reads the same maximum
    as an impulse (force x duration). The paper's maxima (section 5.1: forward, at
    mid-step) are marked at the protocol's phase in the forward panel. A dotted segment
    rises from a cell's first failure to the highest force that recovered above it (a
    non-monotone response). Cells that raised are gaps in their lines.

    Args:
        result: an ``experiments.robustness.RobustnessMap``.
        path: PNG file to write; parent directories are created.
        paper: the paper's maximum push per strategy [N] (default ``PAPER_MAX_PUSH``).
        provenance: what made the map, recorded in the PNG (default: its settings and engine).

    Returns:
        The ``matplotlib.figure.Figure``, already saved and closed.
    """
    from ..control.controller import STRATEGIES
    from ..experiments.sweep import PAPER_MAX_PUSH

    paper = PAPER_MAX_PUSH if paper is None else paper
    s = result.settings
    duration = s.push_duration
    colours = {strategy: f"C{i}" for i, strategy in enumerate(STRATEGIES)}
    n = len(s.directions)
    fig, axes = plt.subplots(1, n, figsize=(5.6 * n, 4.6), squeeze=False)
    for ax, angle in zip(axes[0], s.directions, strict=True):
        for strategy in s.strategies:
            cells = [result.cells.get((p, angle, strategy)) for p in s.phases]
            ax.plot(s.phases, [np.nan if c is None else c.max_push_N for c in cells], "o-", ms=4, lw=1.5,
                    color=colours[strategy], label=f"{strategy}")
            for c in cells:  # forces above the first failure that recovered again
                if c is not None and c.non_monotone_N:
                    ax.plot([c.phase, c.phase], [c.first_failure_N, max(c.non_monotone_N)], ":", lw=1.5,
                            color=colours[strategy])
                    ax.plot(c.phase, max(c.non_monotone_N), "v", ms=5, color=colours[strategy])
        if angle == 0.0:
            phase = s.config.push.phase
            for strategy in s.strategies:
                ax.plot(phase, paper[strategy], "*", ms=13, mfc="none", mew=1.3, color=colours[strategy])
            ax.plot([], [], "*", ms=11, mfc="none", color="0.3", label="the paper's, forward at mid-step (section 5.1)")
            ax.axvline(phase, color="0.6", lw=0.8, ls=":")
        ax.set_title(f"push {direction_label(angle)}", fontsize=10)
        ax.set_xlabel(f"push start: p2 / T* in step {s.config.push.step} [-]")
        ax.set_ylabel("maximum recoverable push [N]")
        ax.set_xlim(-0.02, 1.0)
        ax.set_ylim(bottom=0.0)
        ax.grid(alpha=0.3)
        ax.secondary_yaxis("right", functions=(lambda f: f * duration, lambda i: i / duration)).set_ylabel(
            "as an impulse [N s]")
    handles: dict[str, Any] = {}
    for ax in axes[0]:
        handles.update(zip(ax.get_legend_handles_labels()[1], ax.get_legend_handles_labels()[0], strict=True))
    if any(c.non_monotone_N for c in result.cells.values()):
        (handles["recovers again above its first failure"],) = axes[0][0].plot([], [], ":v", ms=5, color="0.3")
    fig.legend(list(handles.values()), list(handles), loc="lower center", ncol=len(handles), fontsize=9,
               frameon=False)
    fig.suptitle(f"Robustness map: {duration * 1e3:g} ms push at the trunk's centre of mass, "
                 f"engine '{s.engine}', {s.verdict} verdict", fontsize=11)
    fig.tight_layout(rect=(0.0, 0.06, 1.0, 1.0))
    _save(fig, path, provenance or make_provenance(s.config, None, None, s.engine))
    return fig


def figure_sensitivity(result, path: str | Path, provenance: Mapping[str, Any] | None = None,
                       band: float = 0.25):
    """Each maximum recoverable push against each gain, one gain at a time, around the fit and the defaults.

    One row per strategy, one column per gain; the gain's axis is logarithmic, as is the
    force's. Solid: the gain moved away from the fitted gains; dashed: from the defaults.
    The paper's maximum (section 5.1) is the horizontal line, with a band of +-``band`` around it.

    Args:
        result: an ``experiments.calibration.CalibrationResult`` with its sensitivity study.
        path: PNG file to write; parent directories are created.
        provenance: what made it, recorded in the PNG (default: the defaults' settings).
        band: relative half-width of the band around the paper's value [-].

    Returns:
        The ``matplotlib.figure.Figure``, already saved and closed.

    Raises:
        ParameterError: the result holds no sensitivity study.
    """
    from ..control.controller import STRATEGIES
    from ..experiments.calibration import UNITS
    from ..experiments.sweep import PAPER_MAX_PUSH

    points = result.sensitivity
    if not points:
        raise ParameterError("the calibration has no sensitivity study to draw (run it with one)")
    parameters = list(dict.fromkeys(p.parameter for p in points))
    centres = {"fit": (result.fit.best.gains, "-", "o", "around the fit"),
               "default": (result.default_gains, "--", "s", "around the defaults")}
    fig, axes = plt.subplots(len(STRATEGIES), len(parameters), figsize=(3.1 * len(parameters), 2.35 * len(STRATEGIES)),
                             squeeze=False, sharex="col")
    for i, strategy in enumerate(STRATEGIES):
        paper = PAPER_MAX_PUSH[strategy]
        for j, parameter in enumerate(parameters):
            ax = axes[i][j]
            ax.axhspan(paper * (1 - band), paper * (1 + band), color="0.85", lw=0)
            ax.axhline(paper, color="0.3", lw=1.0)
            for centre, (gains, style, marker, label) in centres.items():
                line = sorted((p.value, p.max_push_N[strategy]) for p in points
                              if p.centre == centre and p.parameter == parameter)
                colour = "C0" if centre == "fit" else "C1"
                ax.plot(*zip(*line, strict=True), style, marker=marker, ms=3.5, lw=1.2, color=colour, label=label)
                ax.axvline(gains[parameter], color=colour, lw=0.7, ls=":")
            ax.set_xscale("log")
            ax.set_yscale("log")
            for axis, subs in ((ax.xaxis, (1.0, 2.0, 5.0)), (ax.yaxis, (1.0, 1.5, 2.0, 3.0, 5.0, 7.0))):
                axis.set_major_locator(matplotlib.ticker.LogLocator(subs=subs))  # plain numbers
                axis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda v, _: f"{v:g}"))
                axis.set_minor_formatter(matplotlib.ticker.NullFormatter())
            ax.grid(alpha=0.3, which="both")
            ax.tick_params(labelsize=7)
            if i == len(STRATEGIES) - 1:
                ax.set_xlabel(f"{parameter} [{UNITS[parameter]}]", fontsize=9)
            if j == 0:
                ax.set_ylabel(f"{strategy}: max push [N]", fontsize=9)
    handles, labels = axes[0][0].get_legend_handles_labels()
    handles.append(plt.Rectangle((0, 0), 1, 1, color="0.85"))
    labels.append(f"the paper's maximum, +-{band:.0%}")
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=9, frameon=False)
    fig.suptitle("Maximum recoverable push against each gain, one at a time (forward, mid-step, commanded verdict)",
                 fontsize=10)
    fig.tight_layout(rect=(0.0, 0.04, 1.0, 0.98))
    _save(fig, path, provenance or make_provenance(DEFAULT, None, None, "rigid"))
    return fig

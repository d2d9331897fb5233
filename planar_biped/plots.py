"""Matplotlib figures of the paper: 4 (stick figures), 5 (one joint over p), 6 (p1-interpolations).

Functions take library objects and write PNG files; the Agg backend is used so that they
run headless.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402

from .family import Family  # noqa: E402
from .model import Q1_NAMES, Biped, other_side  # noqa: E402

_JOINT_LABELS = ("stance ankle", "stance knee", "stance hip", "swing hip", "swing knee")


def stick_points(biped: Biped, q1: np.ndarray, x_sole: float = 0.0, side: str = "left") -> dict[str, np.ndarray]:
    """World (x, z) [m] of the joints, trunk COM and feet for a single-support pose."""
    q, _ = biped.full_state(side, x_sole, q1)
    model, data = biped.full, biped.full_data
    pin.framesForwardKinematics(model, data, q)
    swing = other_side(side)
    out = {}
    for role, s in (("stance", side), ("swing", swing)):
        for part in ("hip", "knee", "ankle"):
            out[f"{role}_{part}"] = data.oMi[model.getJointId(f"{s}_{part}")].translation[[0, 2]].copy()
        for part in ("heel", "toe"):
            out[f"{role}_{part}"] = data.oMf[model.getFrameId(f"{s}_{part}")].translation[[0, 2]].copy()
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


def figure4(biped: Biped, family: Family, path: str | Path, frames: int = 9) -> Path:
    """Stick figures of the preferred gait (top) and of the family's mid-step poses (bottom)."""
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(9, 7.5), gridspec_kw={"height_ratios": [1.1, 1]})
    g = family.gaits[0]
    cmap = plt.get_cmap("viridis")
    for i, t in enumerate(np.linspace(0.0, g.duration, frames)):
        _draw(ax1, stick_points(biped, g.q(t)), cmap(i / (frames - 1)))
    ax1.axhline(0.0, color="k", lw=0.8)
    ax1.set_title(f"(a) preferred gait: p1* = {g.step_length:.3f} m, T* = {g.duration:.3f} s "
                  f"(paper 0.462 m, 0.462 s); colour: time 0 (dark) to T*")
    ax1.set_aspect("equal")
    ax1.set_xlabel("x [m]")
    ax1.set_ylabel("z [m]")
    lengths = sorted(x.step_length for x in family.gaits)
    spacing = 1.0  # [m] between the drawings of successive step lengths
    for n, L in enumerate(lengths):
        x0 = spacing * n
        c = cmap(n / (len(lengths) - 1))
        for t, alpha in ((family.T_star / 2, 0.4), (family.T_star, 1.0)):
            _draw(ax2, stick_points(biped, family.positions(L, t), x_sole=x0), c, alpha=alpha)
        ax2.text(x0 + L / 2, -0.15, f"p1 = {L:.3f}", ha="center", fontsize=8)
    ax2.axhline(0.0, color="k", lw=0.8)
    ax2.set_title("(b) family q1d(p1, p2) at p2 = T*/2 (faded) and T* (touchdown) for the nine step lengths")
    ax2.set_aspect("equal")
    ax2.set_xlabel("x [m] (each step drawn at its own offset)")
    ax2.set_ylabel("z [m]")
    fig.tight_layout()
    return _save(fig, path)


def figure5(family: Family, path: str | Path, joint: int = 2) -> Path:
    """One joint's reference q1d over (p1, p2), as filled contours."""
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
    return _save(fig, path)


def figure6(biped: Biped, family: Family, path: str | Path) -> Path:
    """Mid-step and end positions, start and end velocities vs p1: polynomials and the nine gaits."""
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
    return _save(fig, path)


def save_gait_figures(biped: Biped, family: Family, directory: str | Path) -> list[Path]:
    """Write figures 4, 5 and 6 into ``directory``; return their paths."""
    d = Path(directory)
    return [figure4(biped, family, d / "fig4_gaits.png"), figure5(family, d / "fig5_joint_surface.png"),
            figure6(biped, family, d / "fig6_interpolation.png")]


def _save(fig, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path

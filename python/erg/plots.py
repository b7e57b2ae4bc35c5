"""PNG plots of a simulation run (``erg.sim.SimResult``), drawn with matplotlib's Agg
backend (no display needed).

:func:`save_plots` writes them all; each ``plot_*`` function returns one figure:
joint positions, torques and joint speeds against their limits, end-effector speed,
minimum obstacle and self distance against the margins, Δ with the limiting class, with
people the minimum robot–person distance and Δ with the halts, and a 3-D view of the
arm, the obstacles and the end-effector path at a few instants.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402  (after the backend is chosen)
import numpy as np  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402

__all__ = [
    "plot_arm_3d",
    "plot_delta",
    "plot_distances",
    "plot_ee_speed",
    "plot_humans",
    "plot_joint_positions",
    "plot_joint_speeds",
    "plot_torques",
    "save_plots",
]

_LIMIT = dict(color="tab:red", linestyle="--", linewidth=1.0)
_MARGIN = dict(color="tab:orange", linestyle=":", linewidth=1.0)
# Number of arm snapshots in the 3-D view.
SNAPSHOTS = 4


def _per_joint(t, series, lower, upper, title: str, ylabel: str, label: str = "", extra=()):
    """One subplot per joint: ``series`` (N, n), named ``label``, against the limits
    ``lower``/``upper`` (n,); ``extra`` are further (label, (N, n) array, line style)
    to overlay."""
    n = series.shape[1]
    rows = (n + 1) // 2
    fig, axes = plt.subplots(rows, 2, figsize=(11, 2.0 * rows), sharex=True, squeeze=False)
    for j, ax in enumerate(axes.flat):
        if j >= n:
            ax.axis("off")
            continue
        ax.plot(t, series[:, j], label=label if extra else None, linewidth=1.2)
        for name, values, style in extra:
            ax.plot(t, values[:, j], style, label=name, linewidth=1.0)
        ax.axhline(lower[j], **_LIMIT)
        ax.axhline(upper[j], label="limit", **_LIMIT)
        ax.set_ylabel(f"j{j + 1} ({ylabel})")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="best", fontsize=7)
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def plot_joint_positions(result, robot):
    """Joint positions q with the applied and target references and the joint ranges."""
    log = result.log
    return _per_joint(
        log["t"], log["q"], robot.q_min, robot.q_max, "joint positions", "rad", label="q",
        extra=(("q_v (applied)", log["q_v"], "--"), ("q_r (target)", log["q_r"], ":")),
    )


def plot_torques(result, robot):
    """Commanded torques (the ones judged) and the applied (clipped) ones, with limits."""
    log = result.log
    return _per_joint(
        log["t"], log["tau"], robot.tau_min, robot.tau_max, "joint torques", "N·m", label="commanded",
        extra=(("applied (clipped)", log["tau_applied"], ":"),),
    )


def plot_joint_speeds(result, robot):
    """Joint speeds with ±dq_max."""
    log = result.log
    return _per_joint(log["t"], log["dq"], -robot.dq_max, robot.dq_max, "joint speeds", "rad/s")


def _against_limit(ax, t, values, limit, margin, label: str, unit: str, lower: bool):
    """``values`` (N,) with the hard ``limit`` and the governor's ``limit ∓ margin``."""
    ax.plot(t, values, linewidth=1.2)
    ax.axhline(limit, label="limit", **_LIMIT)
    ax.axhline(limit + margin if lower else limit - margin, label="limit with margin δ", **_MARGIN)
    ax.set_ylabel(f"{label} ({unit})")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=7)


def plot_ee_speed(result):
    """End-effector linear and angular speed with Config.ee_speed limits and margins."""
    log, ee = result.log, result.scenario.config.ee_speed
    fig, (a, b) = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
    _against_limit(a, log["t"], log["ee_linear_speed"], ee.v_max, ee.delta_linear, "‖v‖", "m/s", False)
    _against_limit(b, log["t"], log["ee_angular_speed"], ee.omega_max, ee.delta_angular, "‖ω‖", "rad/s", False)
    b.set_xlabel("t (s)")
    fig.suptitle("end-effector speed")
    fig.tight_layout()
    return fig


def plot_distances(result):
    """Minimum robot–obstacle and self-collision distance with 0 and the margins δ."""
    log, cfg = result.log, result.scenario.config
    fig, (a, b) = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
    obstacle = log["min_obstacle_distance"]
    if np.all(np.isfinite(obstacle)):
        _against_limit(a, log["t"], obstacle, 0.0, cfg.obstacles.delta, "obstacles", "m", True)
    else:
        a.text(0.5, 0.5, "no obstacles in the scene", ha="center", va="center", transform=a.transAxes)
        a.set_ylabel("obstacles (m)")
    _against_limit(b, log["t"], log["min_self_distance"], 0.0, cfg.self_collision.delta, "self", "m", True)
    b.set_xlabel("t (s)")
    fig.suptitle("minimum signed distance")
    fig.tight_layout()
    return fig


def plot_humans(result):
    """Minimum robot–person distance with 0 and the margin δ_h, and Δ, with the
    stretches of Δ = 0 (the arm halted) shaded on both."""
    log, cfg = result.log, result.scenario.config
    t, delta = log["t"], log["delta"]
    fig, (a, b) = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
    _against_limit(a, t, log["min_human_distance"], 0.0, cfg.humans.delta, "robot–person", "m", True)
    b.plot(t, delta, linewidth=1.2)
    b.set_ylabel("Δ (rad/s)")
    b.grid(alpha=0.3)
    for ax in (a, b):
        ax.fill_between(t, 0, 1, where=delta <= 0.0, transform=ax.get_xaxis_transform(),
                        color="tab:gray", alpha=0.2, linewidth=0, label="halted (Δ = 0)")
    b.legend(loc="best", fontsize=7)
    b.set_xlabel("t (s)")
    fig.suptitle(f"people (approach speed bound {cfg.humans.approach_speed:g} m/s)")
    fig.tight_layout()
    return fig


def plot_delta(result):
    """Δ over time, and which constraint class limited it at each tick."""
    log = result.log
    names = list(log["class_names"])
    fig, (a, b) = plt.subplots(2, 1, figsize=(9, 5), sharex=True, gridspec_kw={"height_ratios": (2, 1)})
    a.plot(log["t"], log["delta"], linewidth=1.2)
    a.set_ylabel("Δ (rad/s)")
    a.grid(alpha=0.3)
    b.scatter(log["t"], log["limiting"], c=log["limiting"], cmap="tab10", vmin=0, vmax=9, s=2)
    b.set_yticks(range(len(names)), names, fontsize=7)
    b.set_ylim(-0.5, len(names) - 0.5)
    b.set_ylabel("limiting")
    b.set_xlabel("t (s)")
    b.grid(alpha=0.3)
    fig.suptitle("dynamic safety margin")
    fig.tight_layout()
    return fig


# --------------------------------------------------------------------------
# 3-D view
# --------------------------------------------------------------------------


def _shape_segments(robot, q, shapes):
    """World end points (S, 2, 3) and radii (S,) of the robot's collision shapes at q.
    Boxes are drawn by their centre (none on the Panda)."""
    frames = {}
    segs, radii = [], []
    for s in shapes:
        T = frames.setdefault(s["frame"], robot.frame_placement(q, s["frame"]))
        if s["kind"] == "box":
            a = b = s["pose"][:3, 3]
        else:
            a, b = s["p0"], s["p1"]
        segs.append([T[:3, :3] @ a + T[:3, 3], T[:3, :3] @ b + T[:3, 3]])
        radii.append(s["radius"])
    return np.array(segs), np.array(radii)


def _tube(p0, p1, radius, n: int = 16):
    """Surface grid (3 arrays (2, n)) of a cylinder of ``radius`` from p0 to p1."""
    axis = p1 - p0
    u = np.cross(axis, (1.0, 0.0, 0.0) if abs(axis[0]) < 0.9 * np.linalg.norm(axis) else (0.0, 1.0, 0.0))
    u /= np.linalg.norm(u)
    w = np.cross(axis / np.linalg.norm(axis), u)
    ang = np.linspace(0.0, 2.0 * np.pi, n)
    ring = radius * (np.outer(np.cos(ang), u) + np.outer(np.sin(ang), w))  # (n, 3)
    pts = np.stack((p0 + ring, p1 + ring))  # (2, n, 3)
    return pts[..., 0], pts[..., 1], pts[..., 2]


def _ball(center, radius, n: int = 12):
    """Surface grid (3 arrays (n, n)) of a sphere."""
    u, v = np.meshgrid(np.linspace(0.0, 2.0 * np.pi, n), np.linspace(0.0, np.pi, n))
    return (
        center[0] + radius * np.cos(u) * np.sin(v),
        center[1] + radius * np.sin(u) * np.sin(v),
        center[2] + radius * np.cos(v),
    )


def _plane_polygon(normal, offset, lo, hi):
    """Vertices (K, 3) of the plane normal·p = offset clipped to the box [lo, hi]."""
    n = np.asarray(normal, dtype=float)
    n = n / np.linalg.norm(n)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    pts = []
    for i in range(8):
        for j in range(i + 1, 8):
            if np.count_nonzero(corners[i] != corners[j]) != 1:
                continue  # not an edge of the box
            a, b = corners[i] @ n - offset, corners[j] @ n - offset
            if a * b <= 0.0 and a != b:
                pts.append(corners[i] + a / (a - b) * (corners[j] - corners[i]))
    if len(pts) < 3:
        return None
    pts = np.array(pts)
    c = pts.mean(axis=0)
    u = np.cross(n, (1.0, 0.0, 0.0) if abs(n[0]) < 0.9 else (0.0, 1.0, 0.0))
    u /= np.linalg.norm(u)
    w = np.cross(n, u)
    return pts[np.argsort(np.arctan2((pts - c) @ w, (pts - c) @ u))]


def _draw_obstacle(ax, kind: str, args: dict, lo, hi, alpha: float) -> None:
    style = dict(color="tab:gray", alpha=alpha, linewidth=0)
    if kind == "wall":
        poly = _plane_polygon(args["normal"], args["offset"], lo, hi)
        if poly is not None:
            ax.add_collection3d(Poly3DCollection([poly], facecolor="tab:gray", alpha=0.6 * alpha, edgecolor="none"))
    elif kind == "sphere":
        ax.plot_surface(*_ball(args["center"], args["radius"]), **style)
    elif kind in ("cylinder", "capsule"):
        ax.plot_surface(*_tube(args["p0"], args["p1"], args["radius"]), **style)
        if kind == "capsule":
            for end in (args["p0"], args["p1"]):
                ax.plot_surface(*_ball(end, args["radius"]), **style)
    else:  # box: its 12 edges
        T, h = args["pose"], args["half_extents"]
        signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
        corners = (T[:3, :3] @ (signs * h).T).T + T[:3, 3]
        for i in range(8):
            for j in range(i + 1, 8):
                if np.count_nonzero(signs[i] != signs[j]) == 1:
                    ax.plot(*corners[[i, j]].T, color="tab:gray", alpha=alpha)


def plot_arm_3d(result, robot, snapshots: int = SNAPSHOTS):
    """The arm's collision shapes at ``snapshots`` instants (light to dark), the
    obstacles (moving ones at every instant) and the end-effector path."""
    log, scenario = result.log, result.scenario
    t = log["t"]
    ticks = np.unique(np.linspace(0, t.size - 1, snapshots).round().astype(int))
    shapes = robot.shapes
    arms = [_shape_segments(robot, log["q"][k], shapes) for k in ticks]

    # View box: the arm, its path and the bounded obstacles, with a margin.
    pts = [seg.reshape(-1, 3) for seg, _ in arms] + [log["ee_position"]]
    for ob in scenario.obstacles:
        for key in ("center", "p0", "p1"):
            if key in ob.args:
                r = ob.args["radius"]
                pts.append(np.array([ob.args[key] - r, ob.args[key] + r]))
    pts = np.concatenate(pts)
    lo = np.maximum(pts.min(axis=0) - 0.1, (-1.5, -1.5, -0.1))
    hi = np.minimum(pts.max(axis=0) + 0.1, (1.5, 1.5, 2.0))

    fig = plt.figure(figsize=(9, 8))
    ax = fig.add_subplot(projection="3d")
    for ob in scenario.obstacles:
        times = t[ticks] if ob.motion is not None else (None,)
        for time_ in times:
            _draw_obstacle(ax, ob.kind, ob.scene_args(time_), lo, hi, 0.35 if ob.motion is None else 0.2)
    colors = plt.get_cmap("viridis")(np.linspace(0.15, 0.85, len(ticks)))
    for (segs, radii), k, color in zip(arms, ticks, colors):
        for (a, b), r in zip(segs, radii):
            # Line width in points ~ the capsule diameter at the figure's scale.
            ax.plot(*np.stack((a, b)).T, color=color, linewidth=max(1.0, 250.0 * r / (hi - lo).max()),
                    solid_capstyle="round", alpha=0.8)
        ax.plot([], [], color=color, linewidth=4, label=f"t = {t[k]:.2f} s")
    ax.plot(*log["ee_position"].T, color="tab:red", linewidth=1.2, label="end-effector path")
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(hi - lo)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title(f"{scenario.name}: arm, obstacles and end-effector path")
    fig.tight_layout()
    return fig


def save_plots(result, out_dir: str | Path) -> list[Path]:
    """Write every plot of ``result`` as a PNG into ``out_dir`` (created); returns the paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    robot = result.scenario.build_robot()
    figures = {
        "joint_positions": plot_joint_positions(result, robot),
        "torques": plot_torques(result, robot),
        "joint_speeds": plot_joint_speeds(result, robot),
        "ee_speed": plot_ee_speed(result),
        "distances": plot_distances(result),
        "delta": plot_delta(result),
        "arm_3d": plot_arm_3d(result, robot),
    }
    if np.any(np.isfinite(result.log["min_human_distance"])):
        figures["humans"] = plot_humans(result)
    paths = []
    for name, fig in figures.items():
        path = out / f"{name}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths

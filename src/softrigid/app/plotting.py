"""Figures of fingers and closing motions (matplotlib, no screen needed)."""

from __future__ import annotations

from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from ..analysis.gripper import ClosingSweep
from ..mechanics.kinematics import forward


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def draw_closing(ax, sweeps: Sequence[ClosingSweep], title: str, color: str, snapshots: int = 5,
                 plane: tuple[int, int] = (0, 1)) -> None:
    """Finger shapes at a few tensions and the fingertip trajectories, on one axes (mm)."""
    i, j = plane
    for sweep in sweeps:
        steps = np.unique(np.linspace(0, len(sweep.tensions) - 1, snapshots).round().astype(int))
        for k, s in enumerate(steps):
            line = forward(sweep.chain, sweep.q[s]).centerline() * 1e3
            alpha = 0.25 + 0.75 * k / max(len(steps) - 1, 1)
            label = f"shape at {sweep.tensions[s]:.2g} N" if sweep is sweeps[0] else None
            ax.plot(line[:, i], line[:, j], "-", color=color, alpha=alpha, lw=2.5, solid_capstyle="round", label=label)
        tips = sweep.tip_positions * 1e3
        ax.plot(tips[:, i], tips[:, j], "--", color="k", lw=1.2,
                label="fingertip trajectory" if sweep is sweeps[0] else None)
        ax.plot(tips[-1, i], tips[-1, j], "o", color="k", ms=4)
    ax.axhline(0.0, color="0.4", lw=3, label="palm")
    ax.set_aspect("equal")
    ax.set_xlabel("palm x (mm)")
    ax.set_ylabel("palm y (mm)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower center")


def plot_closing_comparison(configurations: Sequence[tuple[str, Sequence[ClosingSweep]]], path: Path,
                            unobstructed: Optional[Sequence[ClosingSweep]] = None,
                            colors: Sequence[str] = ("tab:blue", "tab:red", "tab:green", "tab:purple")) -> list[Path]:
    """One panel per configuration, plus a panel comparing the fingertip paths.

    The last panel shows the first finger's fingertip height against its travel toward
    the palm centre: from ``unobstructed`` sweeps (one per configuration, the finger
    closing alone past the point where it would meet the other) when given, else from
    the configurations' own sweeps. Writes ``path`` (PNG) and an SVG beside it.
    """
    plt = _pyplot()
    n = len(configurations)
    fig, axes = plt.subplots(1, n + 1, figsize=(4.6 * (n + 1), 4.8), constrained_layout=True)
    for ax, (label, sweeps), color in zip(axes, configurations, colors):
        draw_closing(ax, sweeps, label, color)
    ax = axes[-1]
    paths = unobstructed if unobstructed is not None else [sweeps[0] for _, sweeps in configurations]
    for (label, sweeps), free, color in zip(configurations, paths, colors):
        base = free.chain.base[:3, 3]
        inward = free.chain.base[:3, 1]  # the finger's closing side, in the palm frame
        travel = (free.tip_positions - base) @ inward * 1e3
        ax.plot(travel, free.tip_positions[:, 1] * 1e3, "-", color=color, lw=2, label=label.split(":")[0])
        met = sweeps[0].tip_positions[-1]
        ax.plot((met - base) @ inward * 1e3, met[1] * 1e3, "o", color=color, ms=7,
                label=f"{label.split(':')[0]}: fingertips meet ({sweeps[0].tensions[-1]:.2g} N)")
    ax.axhline(0.0, color="0.4", lw=3)
    ax.set_xlabel("fingertip travel toward the palm centre (mm)")
    ax.set_ylabel("fingertip height above the palm (mm)")
    ax.set_title("fingertip paths (one finger closing alone)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=130)
    svg = path.with_suffix(".svg")
    fig.savefig(svg)
    plt.close(fig)
    return [path, svg]


def ellipsoid_surface(ellipsoid, scale: float, resolution: int = 24):
    """Mesh (x, y, z) of an ellipsoid drawn ``scale`` times its size around its centre."""
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, resolution), np.linspace(0, np.pi, resolution // 2))
    sphere = np.stack([np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v)])
    a = ellipsoid.axes * np.where(np.isfinite(ellipsoid.semi_axes), ellipsoid.semi_axes, 0.0)
    pts = np.einsum("ij,jkl->ikl", a * scale, sphere) + ellipsoid.center[:, None, None]
    return pts[0], pts[1], pts[2]


def draw_finger_3d(ax, chain, q, color: str, alpha: float = 1.0, label=None) -> None:
    line = forward(chain, q).centerline() * 1e3
    ax.plot(line[:, 0], line[:, 1], line[:, 2], "-", color=color, lw=2.5, alpha=alpha, label=label)


def draw_ellipsoid_3d(ax, ellipsoid, scale_mm: float, color: str, alpha: float = 0.35) -> None:
    """Ellipsoid at its centre (mm axes), its largest finite semi-axis drawn ``scale_mm`` long."""
    finite = ellipsoid.semi_axes[np.isfinite(ellipsoid.semi_axes)]
    if finite.size == 0 or finite.max() <= 0:
        return
    x, y, z = ellipsoid_surface(ellipsoid, scale_mm / finite.max() * 1e-3)
    ax.plot_surface(x * 1e3, y * 1e3, z * 1e3, color=color, alpha=alpha, linewidth=0)


def equal_3d(ax) -> None:
    """Equal scales on the three axes of a 3D plot (mm), with axis labels."""
    lims = np.array([ax.get_xlim3d(), ax.get_ylim3d(), ax.get_zlim3d()])
    centre, half = lims.mean(axis=1), (lims[:, 1] - lims[:, 0]).max() / 2
    ax.set_xlim3d(centre[0] - half, centre[0] + half)
    ax.set_ylim3d(centre[1] - half, centre[1] + half)
    ax.set_zlim3d(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_zlabel("z (mm)")


def draw_ellipse(ax, matrix2: np.ndarray, color: str, label: str, scale: float = 1.0) -> None:
    """The ellipse ``{matrix2 u : |u| = 1}`` (a symmetric 2x2 map, e.g. a stiffness block)."""
    t = np.linspace(0, 2 * np.pi, 200)
    pts = (matrix2 * scale) @ np.stack([np.cos(t), np.sin(t)])
    ax.plot(pts[0], pts[1], "-", color=color, lw=2, label=label)
    ax.fill(pts[0], pts[1], color=color, alpha=0.15)


def save(fig, path: Path, svg: bool = True) -> list[Path]:
    """Save a figure as PNG (and SVG beside it); close it; return the paths."""
    plt = _pyplot()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=130)
    out = [path]
    if svg:
        fig.savefig(path.with_suffix(".svg"))
        out.append(path.with_suffix(".svg"))
    plt.close(fig)
    return out


def plot_analysis(model, equilibria: dict, ellipsoids: dict, grasp, path: Path) -> list[Path]:
    """Fingers with their fingertip stiffness (red) and angular manipulability (green)
    ellipsoids in 3D, and the grasp stiffness ellipse in the palm x-y plane."""
    plt = _pyplot()
    fig = plt.figure(figsize=(11, 5), constrained_layout=True)
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    for chain in model.chains:
        name = chain.finger.name
        draw_finger_3d(ax, chain, equilibria[name].q, "tab:blue", label=f"finger {name}")
        draw_ellipsoid_3d(ax, ellipsoids[name].stiffness_angular, 12.0, "tab:red")
        draw_ellipsoid_3d(ax, ellipsoids[name].manipulability_angular, 12.0, "tab:green")
    equal_3d(ax)
    ax.set_title("angular ellipsoids at the fingertips (as Fig. 3 c, d)\nred: stiffness, green: manipulability; "
                 "largest semi-axis drawn 12 mm")
    ax2 = fig.add_subplot(1, 2, 2)
    block = grasp.grasp_stiffness[3:5, 3:5] / 1e3
    draw_ellipse(ax2, block, "tab:red", f"{grasp.stiffness_model} joints")
    draw_ellipse(ax2, grasp.grasp_stiffness_underactuated[3:5, 3:5] / 1e3, "tab:purple", "motor locked")
    ax2.set_aspect("equal")
    ax2.set_xlabel("k_x (N/mm)")
    ax2.set_ylabel("k_y (N/mm)")
    ax2.set_title(f"grasp stiffness in the palm x-y plane ({len(grasp.contacts)} {grasp.contact_model} contacts)")
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=8)
    return save(fig, path)


# ----------------------------------------------------------------------------- grasps
def _box_outline(pose: np.ndarray, size) -> np.ndarray:
    """(5, 2) outline in the palm x-y plane of a box's mid-section (size = full edges)."""
    hx, hy = 0.5 * size[0], 0.5 * size[1]
    local = np.array([[-hx, -hy, 0, 1], [hx, -hy, 0, 1], [hx, hy, 0, 1], [-hx, hy, 0, 1], [-hx, -hy, 0, 1]])
    return (pose @ local.T).T[:, :2]


def finger_outlines(chain, q) -> list[np.ndarray]:
    """Outlines (palm x-y, m) of a finger's phalanges and soft-joint pieces, as solids."""
    from ..mechanics.chain import translation

    state = forward(chain, q)
    out = []
    for m, module in enumerate(chain.finger.modules):
        joint = module.joint
        section = getattr(joint, "section", None)
        thickness = float(getattr(section, "thickness", 0.0) or 0.0) or 0.004
        for e in chain.joint_elements(m):
            if chain.is_revolute[e]:
                continue
            poses, _ = state.section(e, np.linspace(0.0, chain.lengths[e], 5))
            top = [(g @ np.array([0, thickness / 2, 0, 1]))[:2] for g in poses]
            bottom = [(g @ np.array([0, -thickness / 2, 0, 1]))[:2] for g in poses][::-1]
            out.append(np.array(top + bottom + top[:1]))
        if module.link is not None:
            link = module.link
            pose = state.pose(chain.link_frames[m]) @ translation(link.length / 2)
            out.append(_box_outline(pose, (link.length, link.height)))
    return out


def _shape_outline(shape, pose) -> np.ndarray:
    from ..geometry import Box, Capsule, Cylinder, Sphere

    if isinstance(shape, Box):
        return _box_outline(pose, shape.size)
    if isinstance(shape, (Sphere, Cylinder, Capsule)):
        t = np.linspace(0, 2 * np.pi, 64)
        return pose[:2, 3] + shape.radius * np.stack([np.cos(t), np.sin(t)], axis=1)
    vertices = getattr(shape, "vertices", None)
    if vertices is not None:
        from scipy.spatial import ConvexHull

        pts = (pose[:3, :3] @ np.asarray(vertices).T).T[:, :2] + pose[:2, 3]
        hull = ConvexHull(pts)
        return pts[list(hull.vertices) + [hull.vertices[0]]]
    return np.zeros((0, 2))


def plot_grasp(scene, grasp, folder: Path, snapshots: int = 3) -> list[str]:
    """Figures of a grasp: the gripper plane face-on at a few steps, bodies drawn as
    solids, the objects, and the contact forces on the objects as arrows (their scale
    stated); and the tendon travel and contact forces along the closing."""
    from ..mechanics.chain import Chain

    plt = _pyplot()
    chains = [Chain.from_finger(f) for f in scene.gripper.fingers]
    good = [s for s in grasp.steps if s.converged]
    if not good:
        return []
    picks = [good[int(round(i))] for i in np.linspace(0, len(good) - 1, min(snapshots, len(good)))]
    fig, axes = plt.subplots(1, len(picks), figsize=(4.2 * len(picks), 4.4), squeeze=False)
    biggest = max((c.normal_force for s in picks for c in s.contacts), default=0.0)
    scale = 0.02 / biggest if biggest > 0 else 0.0  # the largest force drawn 20 mm long
    palm = getattr(scene.gripper, "palm", None)
    for ax, s in zip(axes[0], picks):
        if palm is not None:
            o = _shape_outline(palm.shape, palm.pose) * 1e3
            ax.fill(o[:, 0], o[:, 1], color="0.8", lw=0.5, ec="0.4")
        for i, obj in enumerate(scene.objects):
            o = _shape_outline(obj.shape, s.solid_poses[i]) * 1e3
            ax.fill(o[:, 0], o[:, 1], color="#f2d7a0", ec="#a0783c", lw=1.0, alpha=0.9)
        for f, chain in enumerate(chains):
            for outline in finger_outlines(chain, s.q[f]):
                o = outline * 1e3
                ax.fill(o[:, 0], o[:, 1], color=f"C{f}", alpha=0.55, ec=f"C{f}", lw=0.8)
        for c in s.contacts:
            p, n = np.array(c.point) * 1e3, np.array(c.normal)
            ax.annotate("", xy=p[:2] + 1e3 * scale * c.normal_force * n[:2], xytext=p[:2],
                        arrowprops=dict(arrowstyle="->", color="crimson", lw=1.2))
        ax.set_aspect("equal")
        ax.set_title(f"tension {s.tension:.3g} N, {len(s.contacts)} contacts", fontsize=9)
        ax.set_xlabel("palm x (mm)")
        ax.set_ylabel("palm y (mm)")
    fig.suptitle(f"{scene.name}: gripper plane face-on; arrows: contact forces on the objects "
                 f"({biggest:.3g} N drawn 20 mm long)" if biggest else f"{scene.name}: gripper plane face-on",
                 fontsize=9)
    fig.tight_layout()
    written = [p.name for p in save(fig, folder / "grasp.png")]
    plt.close(fig)
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(9, 3.6))
    tension = [s.tension for s in good]
    for f, name in enumerate(grasp.finger_names):
        a1.plot(tension, [1e3 * s.tendon_travel[f] for s in good], label=name)
    a1.set_xlabel("motor tension (N)")
    a1.set_ylabel("tendon travel (mm)")
    a1.legend()
    a2.plot(tension, [sum(c.normal_force for c in s.contacts if c.finger) for s in good])
    a2.set_xlabel("motor tension (N)")
    a2.set_ylabel("total finger contact force (N)")
    fig.tight_layout()
    written += [p.name for p in save(fig, folder / "grasp_closing.png")]
    plt.close(fig)
    return written

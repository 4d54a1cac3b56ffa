"""Figures of fingers, closings, ellipsoids and grasps (matplotlib, no screen needed).

Bodies are drawn as solids: a phalanx as its posed box (``length x height x width`` from
its proximal end along the link frame's x), a soft joint as its rectangular section
(``thickness x width``, local y and z) swept along the solved rod centreline. In a 2D
view (a :class:`~softrigid.analysis.view.GripperView`, derived from the design and its
closing) each is drawn as its projected outline, filled: the convex hull of the box's
projected corners, and the polygon of the swept section's silhouette edges. Lengths in
figures are mm; the inputs are SI (m).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple, Optional, Sequence

import numpy as np
from numpy.typing import NDArray

from ..analysis.gripper import ClosingSweep
from ..analysis.view import GripperView, direction_label, fingertip_travel, gripper_view, meeting_step, pad_gap
from ..mechanics.chain import Chain
from ..mechanics.kinematics import forward
from ..model.solids import joint_section_size

Array = NDArray[np.float64]

FINGER_COLORS = ("tab:blue", "tab:orange", "tab:purple", "tab:brown", "tab:cyan", "tab:olive", "tab:pink", "tab:gray")
"""Finger colours: none of them the red and green of the ellipsoids."""


def finger_color(f: int) -> str:
    return FINGER_COLORS[f % len(FINGER_COLORS)]


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save(fig, path: Path, svg: bool = True, dpi: int = 130) -> list[Path]:
    """Save a figure as PNG (and SVG beside it); close it (also on failure); return the paths.

    Raises:
        OutputError: naming the file, when it cannot be written."""
    from ..export import writing

    plt = _pyplot()
    path = Path(path)
    out = [path] + ([path.with_suffix(".svg")] if svg else [])
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        for p in out:
            with writing(p):
                fig.savefig(p, dpi=dpi)
    finally:
        plt.close(fig)
    return out


def _shade(color, amount: float):
    """``color`` mixed with white: ``amount`` 1 the colour itself, 0 white (opaque, so that
    overlapping solids do not darken each other)."""
    from matplotlib.colors import to_rgb

    c = np.asarray(to_rgb(color))
    return tuple(1.0 - amount * (1.0 - c))


# ----------------------------------------------------------------------------- solids
@dataclass(frozen=True)
class BodySolid:
    """A posed solid of a finger, palm frame (m).

    Attributes:
        kind: ``"link"`` (a phalanx) or ``"joint"`` (a soft joint).
        module: the module's index.
        corners: a link's (8, 3) box corners; a joint's (K, 4, 3) section corners at K
            cross-sections along its centreline, base to tip (corner order
            ``(+y, +z), (-y, +z), (-y, -z), (+y, -z)`` in the section frame).
        centreline: (K, 3) a joint's section centres (a link's: (2, 3), its axis ends).
    """

    kind: str
    module: int
    corners: Array
    centreline: Array


_SECTION = np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])  # (y, z) signs


def finger_solids(chain: Chain, q, samples: int = 6) -> list[BodySolid]:
    """The posed solids of a finger at joint variables ``q`` (n,): links and soft joints
    (each joint's section at ``samples`` intervals along each of its rod elements)."""
    from ..mechanics.chain import translation

    state = forward(chain, q)
    out = []
    for m, module in enumerate(chain.finger.modules):
        elements = [e for e in chain.joint_elements(m) if not chain.is_revolute[e]]
        if elements:
            t, w = joint_section_size(module.joint)  # the one model (model.solids)
            local = np.column_stack([np.zeros(4), 0.5 * t * _SECTION[:, 0], 0.5 * w * _SECTION[:, 1], np.ones(4)])
            poses = []
            for k, e in enumerate(elements):
                x = np.linspace(0.0, chain.lengths[e], samples + 1)[(1 if k else 0):]
                poses.append(state.section(e, x)[0])
            poses = np.concatenate(poses)
            corners = np.einsum("kij,cj->kci", poses, local)[..., :3]
            out.append(BodySolid("joint", m, corners, poses[:, :3, 3]))
        link = module.link
        if link is not None:
            pose = state.pose(chain.link_frames[m]) @ translation(link.length / 2)
            hx, hy, hz = 0.5 * link.length, 0.5 * link.height, 0.5 * link.width
            local = np.array([[sx * hx, sy * hy, sz * hz, 1.0] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
            corners = (pose @ local.T).T[:, :3]
            axis = (pose @ np.array([[-hx, 0, 0, 1], [hx, 0, 0, 1]]).T).T[:, :3]
            out.append(BodySolid("link", m, corners, axis))
    return out


class Outline(NamedTuple):
    """A solid's projected outline: ``polygon`` (P, 2) m (open, counter-clockwise for a hull),
    ``depth`` m toward the viewer of its centre (draw the farthest first)."""

    kind: str
    module: int
    polygon: Array
    depth: float


def _hull(points2: Array) -> Array:
    from scipy.spatial import ConvexHull

    return points2[ConvexHull(points2).vertices]


def body_outline(solid: BodySolid, view: GripperView) -> Outline:
    """The projected outline of a solid: a box's convex hull of projected corners; a swept
    section's silhouette (at each cross-section the corner farthest to either side of the
    projected centreline), joined tip to base."""
    depth = float(view.depth(solid.centreline).mean())
    if solid.kind == "link":
        return Outline(solid.kind, solid.module, _hull(view.project(solid.corners)), depth)
    corners = view.project(solid.corners)  # (K, 4, 2)
    centre = view.project(solid.centreline)  # (K, 2)
    tangent = np.gradient(centre, axis=0)
    side = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)
    if np.any(np.linalg.norm(side, axis=1) < 1e-12):  # the centreline runs along the view: the hull
        return Outline(solid.kind, solid.module, _hull(corners.reshape(-1, 2)), depth)
    along = np.einsum("kcj,kj->kc", corners, side)
    k = np.arange(len(corners))
    left, right = corners[k, along.argmax(axis=1)], corners[k, along.argmin(axis=1)]
    return Outline(solid.kind, solid.module, np.vstack([left, right[::-1]]), depth)


def finger_outlines(chain: Chain, q, view: GripperView) -> list[Outline]:
    """Outlines (m) of a finger's solids in ``view``, farthest first."""
    return sorted((body_outline(s, view) for s in finger_solids(chain, q)), key=lambda o: o.depth)


def draw_finger(ax, chain: Chain, q, view: GripperView, color, shade: float = 1.0, label=None, zorder: float = 2.0):
    """The finger's solids filled in ``view`` (mm), lighter for a smaller ``shade``."""
    face, edge = _shade(color, 0.55 * shade), _shade(color, 0.35 + 0.65 * shade)
    for i, o in enumerate(finger_outlines(chain, q, view)):
        p = o.polygon * 1e3
        ax.fill(p[:, 0], p[:, 1], fc=face if o.kind == "link" else _shade(color, 0.3 * shade), ec=edge, lw=0.7,
                zorder=zorder, label=label if i == 0 else None)


def shape_outline(shape, pose, view: GripperView) -> Array:
    """Projected outline (P, 2) m of a geometry shape at ``pose`` (4, 4) in ``view``."""
    from ..geometry import Box, Capsule, Cylinder, Plane, Sphere

    t = np.linspace(0.0, 2.0 * np.pi, 48, endpoint=False)
    ring = np.stack([np.cos(t), np.sin(t), np.zeros_like(t)], axis=1)
    if isinstance(shape, Sphere):
        c = view.project(pose[:3, 3])
        return c + shape.radius * ring[:, :2]
    if isinstance(shape, Box):
        h = 0.5 * np.asarray(shape.size)
        local = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h
    elif isinstance(shape, Cylinder):
        local = np.vstack([shape.radius * ring + [0, 0, 0.5 * shape.length], shape.radius * ring - [0, 0, 0.5 * shape.length]])
    elif isinstance(shape, Capsule):
        ends = np.array([[0, 0, 0.5 * shape.length], [0, 0, -0.5 * shape.length]])
        centres = view.project((pose[:3, :3] @ ends.T).T + pose[:3, 3])
        pts = np.vstack([c + shape.radius * ring[:, :2] for c in centres])
        return _hull(pts)
    elif isinstance(shape, Plane):
        return np.zeros((0, 2))
    else:
        local = np.asarray(getattr(shape, "vertices", np.zeros((0, 3))), dtype=float)
        if len(local) < 3:
            return np.zeros((0, 2))
    return _hull(view.project((pose[:3, :3] @ local.T).T + pose[:3, 3]))


def draw_palm(ax, palm, view: GripperView, span_mm: tuple[float, float]) -> None:
    """The palm: its solid's outline (a design with a palm) or the palm line at height 0."""
    if palm is not None:
        o = shape_outline(palm.shape, palm.pose, view) * 1e3
        if len(o):
            ax.fill(o[:, 0], o[:, 1], fc="0.82", ec="0.45", lw=0.8, zorder=1, label="palm")
            return
    ax.plot(span_mm, [0.0, 0.0], "-", color="0.45", lw=3, zorder=1, label="palm")


def label_axes(ax, view: GripperView) -> None:
    """Equal scales, the view's axis labels and a light grid on a 2D axes."""
    ax.set_aspect("equal")
    ax.set_xlabel(view.across_label)
    ax.set_ylabel(view.up_label)
    ax.grid(alpha=0.3)


def horizontal_span(view: GripperView, chains: Sequence[Chain], paths: Sequence[Array], margin: float = 12.0):
    """(min, max) mm along ``across`` of the finger bases and fingertip paths (each (S, 3) m),
    widened by ``margin`` mm."""
    pts = np.vstack([view.project(np.vstack([c.base[:3, 3][None], p])) for c, p in zip(chains, paths)]) * 1e3
    return float(pts[:, 0].min() - margin), float(pts[:, 0].max() + margin)


# ----------------------------------------------------------------------------- closing
class Closing(NamedTuple):
    """One panel of a closing figure: a label, one sweep per finger, the gripper's palm, and
    its view (``None``: :func:`closing_view` of the sweeps).

    A closing with contact also gives ``contacts``: per step of the sweeps, the contacts
    found there (:class:`~softrigid.contact.ContactRecord`, palm frame; drawn at
    the last step), and ``meeting``: the step at which the fingers first touch (marked
    instead of the step at which the fingertips come within one phalanx height, which
    is what a closing without contact can tell). ``contact``: ``False`` for a contact-free
    sweep (said in the legend: its fingers may pass through each other and the palm),
    ``True`` for a closing with contact, ``None`` when not told."""

    label: str
    sweeps: Sequence[ClosingSweep]
    palm: object = None
    view: Optional[GripperView] = None
    contacts: Sequence[Sequence] = ()
    meeting: Optional[int] = None
    contact: Optional[bool] = None


def closing_view(sweeps: Sequence[ClosingSweep], chains: Sequence[Chain] = ()) -> GripperView:
    """The view of a closing: from the fingers and their fingertip paths. ``chains``: every
    finger of the gripper when the sweeps hold only some (the others count at rest)."""
    swept = {s.chain.finger.name: s for s in sweeps}
    chains = list(chains) or [s.chain for s in sweeps]
    return gripper_view(chains, [swept[c.finger.name].tip_positions if c.finger.name in swept else np.zeros((0, 3))
                                 for c in chains])


def closing_meets(sweeps: Sequence[ClosingSweep]) -> Optional[int]:
    """The first step at which two fingertips' pads touch, or ``None``."""
    return meeting_step([s.tip_positions for s in sweeps], pad_gap(sweeps[0].chain))


def draw_closing(ax, closing: Closing, color: Optional[str], view: GripperView, snapshots: int = 4) -> Optional[int]:
    """Finger solids at a few tensions (lighter at lower tensions; all fingers in ``color``,
    or each in its own for ``None``), the fingertip paths and, only where they meet, the
    fingertips' meeting point, in ``view`` (mm). Returns the meeting step or ``None``."""
    sweeps = closing.sweeps
    met = closing.meeting if closing.meeting is not None else closing_meets(sweeps)
    draw_palm(ax, closing.palm, view,
              horizontal_span(view, [s.chain for s in sweeps], [s.tip_positions for s in sweeps]))
    n = len(sweeps[0].tensions)
    steps = np.unique(np.linspace(0, n - 1, snapshots).round().astype(int))
    for f, sweep in enumerate(sweeps):
        for k, s in enumerate(steps):
            shade = 0.3 + 0.7 * k / max(len(steps) - 1, 1)
            label = None
            if f == 0:
                label = f"{sweep.tensions[s]:.3g} N" + ("" if color and len(sweeps) > 1
                                                         else f" (finger {sweep.chain.finger.name})")
                if closing.contact is False and k == len(steps) - 1:
                    label += ", contact-free sweep: fingers may pass through each other"
            elif color is None and k == len(steps) - 1:
                label = f"finger {sweep.chain.finger.name}"
            draw_finger(ax, sweep.chain, sweep.q[s], view, color or finger_color(f), shade, label=label, zorder=2 + k)
        tips = view.project(sweep.tip_positions) * 1e3
        ax.plot(tips[:, 0], tips[:, 1], "--", color="k", lw=1.0, zorder=10,
                label="fingertip path" if f == 0 else None)
    if met is not None:
        pts = np.stack([view.project(s.tip_positions[met]) for s in sweeps]) * 1e3
        ax.plot(pts[:, 0], pts[:, 1], "*", color="gold", mec="k", ms=12, zorder=11,
                label=f"fingertips meet ({sweeps[0].tensions[met]:.3g} N)")
    if len(closing.contacts):
        draw_contact_points(ax, closing.contacts[steps[-1]], view, f"contacts at {sweeps[0].tensions[steps[-1]]:.3g} N")
    ax.set_title(closing.label, fontsize=10)
    label_axes(ax, view)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=3, framealpha=0.85)
    return met


def draw_contact_points(ax, contacts: Sequence, view: GripperView, label: Optional[str] = None) -> None:
    """The points of ``contacts`` (:class:`~softrigid.contact.ContactRecord`, palm
    frame, m) as crosses in ``view`` (mm), labelled once; nothing for no contact."""
    if not len(contacts):
        return
    pts = view.project(np.array([c.point for c in contacts], dtype=float).reshape(-1, 3)) * 1e3
    ax.plot(pts[:, 0], pts[:, 1], "x", color="crimson", ms=8, mew=2, zorder=12, label=label)


def plot_closing_comparison(configurations: Sequence[Closing], path: Path,
                            unobstructed: Optional[Sequence[ClosingSweep]] = None,
                            colors: Sequence[str] = ("tab:blue", "tab:red", "tab:green", "tab:purple")) -> list[Path]:
    """One panel per configuration (the view derived from its fingers and closing), plus a
    panel of the first finger's fingertip height above the palm against its travel toward
    the palm centre: from ``unobstructed`` sweeps (one per configuration, the finger closing
    alone past where it would meet the others) when given, else from the configurations'
    own. The meeting of the fingertips is marked only where it happens. Writes ``path``
    (PNG) and an SVG beside it."""
    from .plotting_planes import closing_panels

    plt = _pyplot()
    n = len(configurations)
    views = [closing.view or closing_view(closing.sweeps) for closing in configurations]
    panels = [(i, sub, v, c) for i, (closing, view) in enumerate(zip(configurations, views))
              for sub, v, c in closing_panels(closing, view, colors[i] if n > 1 else None)]
    fig, axes = plt.subplots(1, len(panels) + 1, figsize=(4.8 * (len(panels) + 1), 6.2), constrained_layout=True)
    met: list = [None] * n
    for ax, (i, sub, v, color) in zip(axes, panels):
        m = draw_closing(ax, sub, color, v)
        met[i] = m if met[i] is None else met[i]
    ax = axes[-1]
    free = unobstructed if unobstructed is not None else [c.sweeps[0] for c in configurations]
    for closing, sweep, view, m, color in zip(configurations, free, views, met, colors):
        name = closing.label.split(":")[0]
        travel, height = fingertip_travel(view, sweep.chain.base[:3, 3], sweep.tip_positions)
        ax.plot(travel * 1e3, height * 1e3, "-", color=color, lw=2,
                label=f"{name}, finger {sweep.chain.finger.name}"
                + (" alone, contact-free" if unobstructed is not None or closing.contact is False else ""))
        if m is not None:
            t, h = fingertip_travel(view, closing.sweeps[0].chain.base[:3, 3], closing.sweeps[0].tip_positions)
            ax.plot(t[m] * 1e3, h[m] * 1e3, "*", color=color, mec="k", ms=12,
                    label=f"{name}: fingertips meet ({closing.sweeps[0].tensions[m]:.3g} N)")
    ax.axhline(0.0, color="0.45", lw=3)
    ax.set_xlabel("fingertip travel toward the palm centre (mm)")
    ax.set_ylabel("fingertip height above the palm (mm)")
    ax.set_title("fingertip paths" + (" (one finger closing alone)" if unobstructed is not None else ""), fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    seen = {v.description if v.planar else "each finger face-on in its closing plane" for v in views}
    fig.suptitle("closing, " + (seen.pop() if len(seen) == 1 else
                                "; ".join(f"{c.label.split(':')[0]} {v.description}" for c, v in zip(configurations, views))),
                 fontsize=9)
    return save(fig, path)


# ----------------------------------------------------------------------------- ellipsoids
def ellipse_points(center2: Array, shape2: Array, scale: float = 1.0, n: int = 120) -> Array:
    """(n, 2) points of the ellipse ``{c + L u : |u| = 1}``, ``L L^T = shape2`` (2x2), times ``scale``."""
    w, v = np.linalg.eigh(0.5 * (shape2 + shape2.T))
    root = v * np.sqrt(np.clip(w, 0.0, None))
    t = np.linspace(0.0, 2.0 * np.pi, n)
    return center2 + scale * (root @ np.stack([np.cos(t), np.sin(t)])).T


def ellipsoid_shadow(ellipsoid, view: GripperView) -> tuple[Array, Array]:
    """``(centre (2,) m, shape (2, 2))`` of an ellipsoid's projection on ``view``, at its
    centre (the fingertip); infinite semi-axes (directions the model cannot move or
    resist in) are left out."""
    finite = np.where(np.isfinite(ellipsoid.semi_axes), ellipsoid.semi_axes, 0.0)
    a = ellipsoid.axes * finite
    return view.project(ellipsoid.center), view.shadow(a @ a.T)


def largest_semi_axis(ellipsoids) -> float:
    """The largest finite semi-axis of ``ellipsoids`` (0 if none)."""
    vals = [e.semi_axes[np.isfinite(e.semi_axes)] for e in ellipsoids]
    vals = np.concatenate([v for v in vals if v.size] or [np.zeros(1)])
    return float(vals.max())


def draw_ellipsoid_shadow(ax, ellipsoid, view: GripperView, mm_per_unit: float, color, label=None,
                          alpha: float = 0.3, zorder: float = 20) -> None:
    """The ellipsoid's shadow at the fingertip, ``mm_per_unit`` mm per unit of its semi-axes."""
    c, s = ellipsoid_shadow(ellipsoid, view)
    p = ellipse_points(c * 1e3, s, mm_per_unit)
    ax.fill(p[:, 0], p[:, 1], fc=color, alpha=alpha, ec=color, lw=1.2, zorder=zorder, label=label)


def scale_for(ellipsoids, drawn_mm: float) -> float:
    """mm per unit that draws the largest finite semi-axis of ``ellipsoids`` ``drawn_mm`` long."""
    big = largest_semi_axis(ellipsoids)
    return drawn_mm / big if big > 0 else 0.0


def scale_text(mm_per_unit: float, units: str) -> str:
    """``10 mm = 0.52 N*m/rad``: a drawing scale for a legend."""
    return f"10 mm = {10.0 / mm_per_unit:.3g} {units}" if mm_per_unit > 0 else "(zero)"


def draw_ellipse(ax, matrix2: np.ndarray, color: str, label: str, scale: float = 1.0) -> None:
    """The ellipse ``{matrix2 u : |u| = 1}`` (a symmetric 2x2 map, e.g. a stiffness block)."""
    t = np.linspace(0, 2 * np.pi, 200)
    pts = (matrix2 * scale) @ np.stack([np.cos(t), np.sin(t)])
    ax.plot(pts[0], pts[1], "-", color=color, lw=2, label=label)
    ax.fill(pts[0], pts[1], color=color, alpha=0.15)


# ----------------------------------------------------------------------------- 3D
_BOX_FACES = ((0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4), (1, 3, 7, 5))


def solid_faces(solid: BodySolid) -> list[Array]:
    """Faces (each (4, 3) m) of a solid: a box's six, a swept section's side quads and end caps."""
    c = solid.corners
    if solid.kind == "link":
        return [c[list(f)] for f in _BOX_FACES]
    faces = [c[0], c[-1]]
    for k in range(len(c) - 1):
        for i in range(4):
            j = (i + 1) % 4
            faces.append(np.array([c[k, i], c[k, j], c[k + 1, j], c[k + 1, i]]))
    return faces


def view_coordinates(view: GripperView, points) -> Array:
    """Points (..., 3) m -> 3D figure coordinates (..., 3) mm: ``(across, -normal, up)`` (right
    handed; palm-frame coordinates along the first two, the height above the palm), so the figure's vertical is the height above the palm and a camera at
    azimuth -90 deg, elevation 0 sees the view face-on."""
    p = np.asarray(points, dtype=float)
    return 1e3 * np.stack([p @ view.across, -(p @ view.normal), (p - view.origin) @ view.up], axis=-1)


def draw_finger_3d(ax, chain: Chain, q, view: GripperView, color, shade: float = 1.0, alpha: float = 0.6) -> None:
    """The finger's solids in a 3D axes (mm, :func:`view_coordinates`)."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    faces = [view_coordinates(view, f) for s in finger_solids(chain, q, samples=4) for f in solid_faces(s)]
    ax.add_collection3d(Poly3DCollection(faces, facecolor=_shade(color, 0.6 * shade), edgecolor=_shade(color, shade),
                                         linewidths=0.3, alpha=alpha))
    line = view_coordinates(view, forward(chain, q).centerline())
    ax.plot(line[:, 0], line[:, 1], line[:, 2], alpha=0.0)  # lets the axes' limits include the finger


def draw_ellipsoid_3d(ax, ellipsoid, view: GripperView, mm_per_unit: float, color: str, alpha: float = 0.35,
                      resolution: int = 24) -> None:
    """The ellipsoid at its centre (the fingertip), ``mm_per_unit`` mm per unit of its
    semi-axes (infinite ones left out), in :func:`view_coordinates`."""
    if mm_per_unit <= 0:
        return
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, resolution), np.linspace(0, np.pi, resolution // 2))
    sphere = np.stack([np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v)], axis=-1)
    a = ellipsoid.axes * np.where(np.isfinite(ellipsoid.semi_axes), ellipsoid.semi_axes, 0.0)
    pts = ellipsoid.center + 1e-3 * mm_per_unit * sphere @ a.T
    x = view_coordinates(view, pts)
    ax.plot_surface(x[..., 0], x[..., 1], x[..., 2], color=color, alpha=alpha, linewidth=0)


def equal_3d(ax, view: GripperView) -> None:
    """Equal scales on the three axes of a 3D plot (mm), labelled from ``view``."""
    lims = np.array([ax.get_xlim3d(), ax.get_ylim3d(), ax.get_zlim3d()])
    centre, half = lims.mean(axis=1), (lims[:, 1] - lims[:, 0]).max() / 2
    ax.set_xlim3d(centre[0] - half, centre[0] + half)
    ax.set_ylim3d(centre[1] - half, centre[1] + half)
    ax.set_zlim3d(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel(view.across_label, fontsize=8)
    ax.set_ylabel(f"along {direction_label(-view.normal)} (mm)", fontsize=8)
    ax.set_zlabel("height above the palm (mm)", fontsize=8)


# ----------------------------------------------------------------------------- analyze
def equilibrium_view(model, equilibria: dict) -> GripperView:
    """The view of a gripper at one equilibrium per finger (the closing from rest to it)."""
    return gripper_view(model.chains, [equilibria[c.finger.name].tip_position for c in model.chains])


def plot_analysis(model, equilibria: dict, ellipsoids: dict, grasp, path: Path, solids=()) -> list[Path]:
    """The gripper plane face-on with the fingers as solids, the objects ``solids`` (``(shape,
    pose)`` pairs), the contacts and their normals, and the shadows of the fingertip angular
    stiffness (red) and manipulability (green) ellipsoids at the fingertips, their scales
    stated; and the grasp stiffness ellipse in the same plane. A gripper that does not close
    in one plane gets one such panel per finger (its closing plane, its contacts) and the
    grasp stiffness ellipse in the palm plane (seen down the fingers)."""
    from .plotting_planes import finger_views

    plt = _pyplot()
    view = equilibrium_view(model, equilibria)
    panels = finger_views(view, model.chains)
    fig, axes = plt.subplots(1, len(panels) + 1, figsize=(5.2 * (len(panels) + 1), 6.4), constrained_layout=True)
    stiff = [ellipsoids[c.finger.name].stiffness_angular for c in model.chains]
    manip = [ellipsoids[c.finger.name].manipulability_angular for c in model.chains]
    ks, km = scale_for(stiff, 12.0), scale_for(manip, 12.0)
    mine = _contacts_of(model, grasp)
    for ax, (v, fingers) in zip(axes, panels):
        draw_palm(ax, model.gripper.palm, v,
                  horizontal_span(v, model.chains, [equilibria[c.finger.name].tip_position[None] for c in model.chains]))
        for shape, pose in solids:
            o = shape_outline(shape, pose, v) * 1e3
            if len(o):
                ax.fill(o[:, 0], o[:, 1], fc="#f2d7a0", ec="#a0783c", lw=1.0, zorder=1.5)
        for k, f in enumerate(fingers):
            chain = model.chains[f]
            draw_finger(ax, chain, equilibria[chain.finger.name].q, v, finger_color(f), label=f"finger {chain.finger.name}")
            draw_ellipsoid_shadow(ax, stiff[f], v, ks, "tab:red",
                                  f"angular stiffness, {scale_text(ks, stiff[f].units)}" if k == 0 else None)
            draw_ellipsoid_shadow(ax, manip[f], v, km, "tab:green",
                                  f"angular manipulability, {scale_text(km, manip[f].units)}" if k == 0 else None)
        shown = [i for i in range(len(grasp.contact_points)) if len(panels) == 1 or mine[i] in fingers]
        if shown:
            p = v.project(grasp.contact_points[shown]) * 1e3
            n = grasp.contact_normals[shown] @ v.basis.T * 8.0  # 8 mm long
            ax.quiver(p[:, 0], p[:, 1], n[:, 0], n[:, 1], angles="xy", scale_units="xy", scale=1.0, color="k",
                      width=0.004, zorder=25, label=f"{len(p)} contacts, normals (8 mm)")
        label_axes(ax, v)
        # equal scales by widening the data limits, not by shrinking the axes inside their slot:
        # the layout then places the legend below the axes where they are (not cut by the edge)
        ax.set_adjustable("datalim")
        # one column, below the axes: as wide as its longest entry, which fits under the panel
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=1)
        who = "" if len(panels) == 1 else f"finger {model.chains[fingers[0]].finger.name}: "
        ax.set_title(f"{who}fingertip ellipsoids at the fingertips\n(their shadows), {v.description}", fontsize=9)
    plane = view if view.planar else view.from_above()
    ax2 = axes[-1]
    k = plane.shadow(grasp.grasp_stiffness[3:, 3:]) / 1e3
    ku = plane.shadow(grasp.grasp_stiffness_underactuated[3:, 3:]) / 1e3
    draw_ellipse(ax2, k, "tab:red", f"{grasp.stiffness_model} joints")
    draw_ellipse(ax2, ku, "tab:purple", "motor locked")
    lim = 1.15 * max(np.abs(np.linalg.eigvalsh(k)).max(), np.abs(np.linalg.eigvalsh(ku)).max(), 1e-12)
    ax2.set_xlim(-lim, lim)
    ax2.set_ylim(-lim, lim)
    ax2.set_aspect("equal")
    ax2.set_xlabel(f"stiffness along {direction_label(plane.across)} (N/mm)")
    ax2.set_ylabel(f"stiffness along {direction_label(plane.up)} (N/mm)")
    what = "in the view plane" if view.planar else "in the palm plane (the grasp is not planar)"
    ax2.set_title(f"grasp stiffness {what}\n({len(grasp.contacts)} {grasp.contact_model} contacts)", fontsize=9)
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2)
    return save(fig, path)


def _contacts_of(model, grasp) -> list:
    """Per contact of ``grasp``, the index of the finger it is on (``None`` if not known)."""
    names = [c.finger.name for c in model.chains]
    out = []
    for c in grasp.contacts:
        name = getattr(c, "finger", None)
        out.append(names.index(name) if name in names else None)
    return out


# ----------------------------------------------------------------------------- grasps
def grasp_view(chains: Sequence[Chain], grasp) -> GripperView:
    """The view of a grasp: from the fingers and their fingertip paths along its steps."""
    good = [s for s in grasp.steps if s.converged]
    return gripper_view(chains, [np.stack([s.tip_positions[f] for s in good]) for f in range(len(chains))])


def plot_grasp(scene, grasp, folder: Path, snapshots: int = 3) -> list[str]:
    """Figures of a grasp: the gripper face-on (the view derived from the fingers and their
    closing) at a few steps, bodies drawn as solids, the objects, and the contact forces on
    the objects as arrows (their scale stated); and the tendon travel and contact forces
    along the closing."""
    plt = _pyplot()
    chains = [Chain.from_finger(f) for f in scene.gripper.fingers]
    good = [s for s in grasp.steps if s.converged]
    if not good:
        return []
    from .plotting_planes import finger_views, involves

    view = grasp_view(chains, grasp)
    rows = finger_views(view, chains)
    picks = [good[int(round(i))] for i in np.linspace(0, len(good) - 1, min(snapshots, len(good)))]
    fig, axes = plt.subplots(len(rows), len(picks), figsize=(4.4 * len(picks), 4.6 * len(rows)), squeeze=False)
    biggest = max((c.normal_force for s in picks for c in s.contacts), default=0.0)
    scale = 0.02 / biggest if biggest > 0 else 0.0  # the largest force drawn 20 mm long
    paths = [np.stack([s.tip_positions[f] for s in good]) for f in range(len(chains))]
    for row, (v, fingers) in zip(axes, rows):
        span = horizontal_span(v, chains, paths)
        names = [chains[f].finger.name for f in fingers]
        for ax, s in zip(row, picks):
            draw_palm(ax, scene.gripper.palm, v, span)
            for i, obj in enumerate(scene.objects):
                o = shape_outline(obj.shape, s.solid_poses[i], v) * 1e3
                if len(o):
                    ax.fill(o[:, 0], o[:, 1], fc="#f2d7a0", ec="#a0783c", lw=1.0, zorder=1.5)
            for f in fingers:
                draw_finger(ax, chains[f], s.q[f], v, finger_color(f))
            heads = []
            shown = [c for c in s.contacts if len(rows) == 1 or any(involves(c, n) for n in names)]
            for c in shown:
                p, n = v.project(np.array(c.point)) * 1e3, v.basis @ np.array(c.normal)
                heads.append(p + 1e3 * scale * c.normal_force * n)
                ax.annotate("", xy=heads[-1], xytext=p, zorder=30, annotation_clip=False,
                            arrowprops=dict(arrowstyle="->", color="crimson", lw=1.2))
            if heads:  # an arrow into the palm ends below it: in the axes too
                ax.update_datalim(np.array(heads))
                ax.autoscale_view()
            label_axes(ax, v)
            who = "" if len(rows) == 1 else f"finger {names[0]} ({v.description}): "
            ax.set_title(f"{who}tension {s.tension:.3g} N, {len(shown)} contacts", fontsize=9)
    where = view.description if view.planar else "each finger face-on in its closing plane"
    fig.suptitle(f"{scene.name}: {where}; arrows: contact forces on the objects "
                 f"({biggest:.3g} N drawn 20 mm long)" if biggest else f"{scene.name}: {where}", fontsize=9)
    fig.tight_layout()
    written = [p.name for p in save(fig, folder / "grasp.png")]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(9, 3.6))
    tension = [s.tension for s in good]
    for names, travel in same_curves(grasp.finger_names, [[1e3 * s.tendon_travel[f] for s in good]
                                                          for f in range(len(grasp.finger_names))]):
        a1.plot(tension, travel, label=names[0] if len(names) == 1 else
                f"{' = '.join(names)} (equal travels: one curve)")
    a1.set_xlabel("motor tension (N)")
    a1.set_ylabel("tendon travel (mm)")
    a1.legend(fontsize=8)
    a2.plot(tension, [sum(c.normal_force for c in s.contacts if c.finger) for s in good])
    a2.set_xlabel("motor tension (N)")
    a2.set_ylabel("total finger contact force (N)")
    fig.tight_layout()
    written += [p.name for p in save(fig, folder / "grasp_closing.png")]
    return written


SAME_CURVE_MM = 1e-3
"""Curves of the tendon travel (mm) closer than this at every step are drawn as one: 1 um, a
thousandth of the travels drawn (tens of mm), well under a line's width (0.1 mm on a 50 mm
axis 3 inches tall is 2e-3 of it), and far above the round-off of mirror-image fingers."""


def same_curves(names: Sequence[str], curves: Sequence[Sequence[float]], tol: float = SAME_CURVE_MM):
    """``[(names, curve)]``: the curves grouped where they agree within ``tol`` at every point
    (the first of a group drawn for all of them)."""
    groups: list = []
    for name, curve in zip(names, curves):
        curve = np.asarray(curve, dtype=float)
        for group in groups:
            if group[1].shape == curve.shape and np.all(np.abs(group[1] - curve) <= tol):
                group[0].append(name)
                break
        else:
            groups.append(([name], curve))
    return groups


def plot_resist(scene, result, path: Path) -> list[Path]:
    """Under displacement control the force (N) against the object's displacement along the
    pull (mm), through the largest force; under force control the displacement (along the
    load and its size) against the force raised, up to where the grasp failed."""
    plt = _pyplot()
    force = np.array([h["force"] for h in result.history], dtype=float)
    disp = np.array([h["object_displacement"] for h in result.history], dtype=float).reshape(-1, 3)
    d = np.asarray(result.direction, dtype=float)
    d = d / np.linalg.norm(d)
    fig, ax = plt.subplots(figsize=(6, 4), constrained_layout=True)
    if getattr(result, "control", "force") == "displacement":  # the force along the pull's path, past its peak
        ax.plot(1e3 * disp @ d, force, "o-", ms=3, label="force along the pull")
        ax.axhline(result.max_force, color="crimson", lw=1, label=f"largest force {result.max_force:.3g} N")
        ax.set_xlabel("object displacement along the pull (mm)")
        ax.set_ylabel("force on the object (N)")
    else:
        ax.plot(force, 1e3 * disp @ d, "o-", ms=3, label="along the load")
        ax.plot(force, 1e3 * np.linalg.norm(disp, axis=1), "s--", ms=3, label="magnitude")
        ax.axvline(result.max_force, color="crimson", lw=1, label=f"largest force held {result.max_force:.3g} N")
        ax.set_xlabel("force on the object (N)")
        ax.set_ylabel("object displacement (mm)")
    ax.set_title(f"{scene.name}: load along {np.round(d, 3).tolist()} (palm frame); failure: {result.failure}",
                 fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return save(fig, path)

"""``softrigid view``: the gripper in 3D in the browser (viser), recomputed as its controls move.

The page (viser's client, shipped inside the ``viser`` package: nothing is downloaded at
run time) shows the bodies of :class:`softrigid.app.view_model.ViewModel` in metres in the
palm frame, palm ``+y`` up: the phalanges (the printable parts, tendon channel included)
posed by their link frames, the soft joints as their sections swept along the solved rods,
the tendons, the palm, a scene's objects, its contacts' forces on the objects as arrows
(``force scale`` mm per N), and on demand a fingertip ellipsoid per finger (its largest
finite semi-axis drawn 20 mm long; the readout gives the values).

Controls: the motor (tension N, or the travel of the motor, mm: the sum of the tendon
travels), each joint's Young's modulus (MPa) or infill (%, from the catalogue; the two
follow each other), *contact* (a design's closing with contact, the default, as ``softrigid
close``: the palm, the other fingers and the finger's own parts are bodies; unchecked, the
fingers are solved alone and the readout says that they may pass through each other), a
fingertip force (N, designs with contact off only), the strain model; the view is
recomputed as they move (updates coalesce: only the latest request is computed). *Play
closing* animates the motor from zero to the control's value. *Save design* writes the
edited design (TOML, :func:`softrigid.io.design.dump_design`); *Export* writes STL, 3MF
(infills from the catalogue) or MJCF, as ``softrigid export`` does.

A refused control shows ``error: field: reason`` (the command line's message) and a solve
that does not converge says so; both keep the last good shape on screen.
"""

from __future__ import annotations

import contextlib
import re
import sys
import threading
import time
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from ..errors import DesignError, MissingDependencyError, OutputError
from .view_model import (CONTACT_OFF, ELLIPSOIDS, MOTOR_CONTROLS, STRAIN_MODELS, Controls, ViewFrame, ViewModel,
                         camera_framing, ellipsoid_drawing)

COLORS = {"palm": (110, 110, 120), "link": (120, 150, 200), "joint": (235, 150, 60), "object": (110, 190, 120),
          "tendon": (200, 30, 30), "contact": (250, 210, 20), "ellipsoid": (170, 90, 220)}
PLAY_FRAMES = 40
"""Frames of the *Play closing* animation."""
PLAY_SECONDS = 2.0
"""Its shortest duration (s)."""
LOADING = "status: **loading**: the gripper's scene and controls are on their way"
"""The readout until the first shape is on the page (the controls appear below it)."""


def _viser():
    try:
        import viser
    except ImportError:
        raise MissingDependencyError("viser", "pip install 'softrigid[view]'", "softrigid view") from None
    return viser


def _wxyz(rotation: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    x, y, z, w = Rotation.from_matrix(rotation).as_quat()
    return np.array([w, x, y, z])


def _segments(points: np.ndarray) -> np.ndarray:
    """A polyline (P, 3) as segments (P - 1, 2, 3)."""
    return np.stack([points[:-1], points[1:]], axis=1).astype(np.float32)


class Viewer:
    """A viser server showing a :class:`ViewModel`, with its controls.

    Args:
        model: the design or scene.
        host, port: where to listen (the page is ``http://host:port/``).
        name: the design's or scene's name (for the title and the files written).
        out_dir: folder for saved designs and exports (default the current folder).
    """

    def __init__(self, model: ViewModel, host: str = "127.0.0.1", port: int = 8080, name: str = "gripper",
                 out_dir: Optional[Path] = None):
        viser = _viser()
        self.model = model
        self.name = re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("._") or "gripper"
        self.out_dir = Path.cwd() if out_dir is None else Path(out_dir)
        with contextlib.redirect_stdout(sys.stderr):  # viser's banner: the URL is the first line of stdout
            self.server = viser.ViserServer(host=host, port=port, label=f"softrigid view: {name}", verbose=False)
        self.host = host
        self._lock = threading.Lock()
        self._wake = threading.Condition(self._lock)
        self._solving = threading.Lock()  # one update at a time (the worker, or Play closing)
        self._pending: Optional[Controls] = None
        self._closed = False
        self._playing = False
        self._controls = model.frame.controls
        self._meshes: dict = {}
        self._joint_faces: dict[str, int] = {}
        self._nodes: dict = {}
        self.last_frame: ViewFrame = model.frame
        self.updates = 0
        self.server.scene.set_up_direction("+y")
        # the first thing a page receives: until the first shape's readout replaces it (it is
        # sent after the scene, so a page shows it while the meshes stream in)
        self._readout = self.server.gui.add_markdown(LOADING)
        self._build_scene(model.frame.controls)
        self._build_gui()
        self._frame_camera()
        self._show(model.update(model.frame.controls))  # the equilibrium under gravity at zero tension
        self._worker = threading.Thread(target=self._run, name="softrigid-view-update", daemon=True)
        self._worker.start()

    @property
    def url(self) -> str:
        host = "127.0.0.1" if self.host in ("0.0.0.0", "") else self.host
        return f"http://{host}:{self.server.get_port()}/"

    def close(self) -> None:
        with self._lock:
            self._closed = True
            self._wake.notify_all()
        self._worker.join(timeout=10.0)
        self.server.stop()

    # ------------------------------------------------------------------ scene
    def _build_scene(self, controls: Controls) -> None:
        scene = self.server.scene
        poses = self.model.static_poses()
        for body in self.model.bodies(controls):
            color = COLORS[body.kind]
            handle = scene.add_mesh_simple(f"/gripper/{body.name}", body.vertices, body.faces, color=color,
                                           flat_shading=body.kind in ("link", "joint", "palm"),
                                           opacity=0.75 if body.kind == "object" else None)
            if body.name in poses:
                handle.position, handle.wxyz = poses[body.name][:3, 3], _wxyz(poses[body.name][:3, :3])
            self._meshes[body.name] = handle
            if body.kind == "joint":
                self._joint_faces[body.name] = len(body.vertices)
        for name, points in self.model.frame.tendons.items():
            self._nodes[f"tendon/{name}"] = scene.add_line_segments(
                f"/gripper/tendons/{name}", _segments(points), COLORS["tendon"], thickness=1e-3)  # m
        scene.add_grid("/grid", width=0.4, height=0.4, cell_size=0.01, section_size=0.05, plane="xz",
                       position=(0.0, self._floor(), 0.0))

    def _floor(self) -> float:
        """Height (palm y, m) of the grid: under the palm, or the fingers' bases."""
        poses = self.model.static_poses()
        for body in self.model.bodies():
            if body.kind == "palm":
                v = body.vertices @ poses["palm"][:3, :3].T + poses["palm"][:3, 3]
                return float(v[:, 1].min()) - 1e-4
        return -1e-3

    def _rebuild_joints(self, controls: Controls) -> None:
        """New joint meshes (a strain model with other elements has other faces)."""
        scene = self.server.scene
        for body in self.model.joint_bodies(controls):
            old = self._meshes.pop(body.name, None)
            if old is not None:
                old.remove()
            self._meshes[body.name] = scene.add_mesh_simple(f"/gripper/{body.name}", body.vertices, body.faces,
                                                            color=COLORS["joint"], flat_shading=True)
            self._joint_faces[body.name] = len(body.vertices)

    def _frame_camera(self) -> None:
        points = []
        poses = self.model.static_poses()
        frame = self.model.frame
        for body in self.model.bodies():
            if body.kind == "joint":
                points.append(frame.joint_vertices[body.name])
            else:
                pose = frame.link_poses.get(body.name, poses.get(body.name, np.eye(4)))
                points.append(body.vertices @ pose[:3, :3].T + pose[:3, 3])
        camera = self.server.initial_camera
        position, look_at = camera_framing(np.concatenate(points), fov=float(camera.fov))
        camera.position, camera.look_at, camera.up = position, look_at, (0.0, 1.0, 0.0)

    def _show(self, frame: ViewFrame) -> None:
        """Put a frame on the page: poses, swept joints, tendons, contacts, ellipsoids, readout."""
        with self.server.atomic():
            if any(n in self._joint_faces and len(v) != self._joint_faces[n] for n, v in frame.joint_vertices.items()):
                self._rebuild_joints(frame.controls)
            for name, pose in frame.link_poses.items():
                handle = self._meshes[name]
                handle.position, handle.wxyz = pose[:3, 3], _wxyz(pose[:3, :3])
            for name, vertices in frame.joint_vertices.items():
                self._meshes[name].vertices = vertices.astype(np.float32)
            for name, points in frame.tendons.items():
                self._nodes[f"tendon/{name}"].points = _segments(points)
            for name, pose in frame.object_poses.items():
                handle = self._meshes[name]
                handle.position, handle.wxyz = pose[:3, 3], _wxyz(pose[:3, :3])
            self._show_contacts(frame)
            self._show_ellipsoids(frame)
            self._follow(frame)
            self._readout.content = self._readout_text(frame)
        self.last_frame = frame
        self.updates += 1

    def _follow(self, frame: ViewFrame) -> None:
        """The motor control not in command follows the solved state: in tension control the
        travel slider shows the motor travel, in travel control the tension slider the motor
        tension (clipped to the slider's range). Set from here, a slider's update carries no
        client and :meth:`_changed` does not ask for a solve."""
        if not frame.ok or not frame.fingers:
            return
        if frame.controls.control == "tension":
            slider, value = self._travel, round(1e3 * float(frame.motor_travel), 3)
        else:
            slider, value = self._tension, round(float(frame.fingers[0].tension), 2)
        if np.isfinite(value):
            slider.value = float(np.clip(value, slider.min, slider.max))

    def _show_contacts(self, frame: ViewFrame) -> None:
        old = self._nodes.pop("contacts", None)
        if old is not None:
            old.remove()
        if not frame.contacts:
            return
        scale = float(self._force_scale.value) / 1000.0  # m per N
        points = np.array([[c.point, np.asarray(c.point) + scale * np.asarray(c.force)] for c in frame.contacts])
        self._nodes["contacts"] = self.server.scene.add_arrows("/contacts", points.astype(np.float32),
                                                               COLORS["contact"], shaft_radius=0.0008,
                                                               head_radius=0.002, head_length=0.004)

    def _show_ellipsoids(self, frame: ViewFrame) -> None:
        for key in [k for k in self._nodes if k.startswith("ellipsoid/")]:
            if key.split("/", 1)[1] not in frame.ellipsoids:
                self._nodes.pop(key).remove()
        for name, e in frame.ellipsoids.items():
            scale, rotation = ellipsoid_drawing(e)
            key = f"ellipsoid/{name}"
            if key not in self._nodes:
                self._nodes[key] = self.server.scene.add_icosphere(f"/ellipsoids/{name}", radius=1.0,
                                                                   color=COLORS["ellipsoid"], opacity=0.45,
                                                                   subdivisions=3)
            node = self._nodes[key]
            node.scale = tuple(float(s) for s in scale)
            node.position, node.wxyz = e.center, _wxyz(rotation)

    def _readout_text(self, frame: ViewFrame) -> str:
        if frame.status == "ok":
            status = "**converged**"
        elif frame.status == "bad input":
            status = f"**refused** error: {frame.message}; showing the last good shape"
        else:
            status = f"**no equilibrium**: {frame.message}; showing the last good shape"
        lines = [f"status: {status}", "", f"update: {1e3 * frame.seconds:.1f} ms"
                 + (f", motor travel {1e3 * frame.motor_travel:.3f} mm" if frame.fingers else ""), "",
                 ("with contact: the palm, the other fingers and the fingers' own parts are bodies"
                  if frame.contact else f"**{CONTACT_OFF}**"), ""]
        for f in frame.fingers:
            x, y, z = 1e3 * f.tip_position
            lines.append(f"- {f.name} fingertip: [{x:.2f}, {y:.2f}, {z:.2f}] mm; tension {f.tension:.3f} N, "
                         f"tendon travel {1e3 * f.travel:.3f} mm" + (f", {f.iterations} Newton iterations, "
                                                                     f"residual {f.residual:.2g}"
                                                                     if not frame.contact else ""))
        if frame.contacts:
            total = sum(c.normal_force for c in frame.contacts)
            lines.append(f"- {len(frame.contacts)} contacts, total normal force {total:.3f} N")
        for name, e in frame.ellipsoids.items():
            axes = ", ".join("inf" if not np.isfinite(a) else f"{a:.4g}" for a in e.semi_axes)
            lines.append(f"- {name} {e.name.replace('_', ' ')}: semi-axes [{axes}] {e.units}")
        return "\n".join(lines)

    # ------------------------------------------------------------------ controls
    def _build_gui(self) -> None:
        gui = self.server.gui
        model = self.model
        with gui.add_folder("Motor"):
            self._control = gui.add_dropdown("control", MOTOR_CONTROLS, initial_value=model.motor_control)
            self._tension = gui.add_slider("tension (N)", min=0.0, max=float(model.tension_max), step=0.01,
                                           initial_value=0.0)
            top = max(round(1e3 * model.travel_max, 3), 1.0)
            self._travel = gui.add_slider("travel (mm)", min=0.0, max=top, step=0.001, initial_value=0.0)
            self._contact = gui.add_checkbox("contact", bool(model.frame.controls.contact), disabled=model.is_scene,
                                             hint="the palm, the other fingers and the fingers' own parts are bodies "
                                                  "(a scene always has contact); unchecked: each finger alone")
            self._play = gui.add_button("Play closing")
        self._joint_inputs: list[list[tuple]] = []
        cat = model.catalogue
        lo, hi = float(cat.setting[0]), float(cat.setting[-1])
        with gui.add_folder("Joints", expand_by_default=False):
            for f, finger in enumerate(model.gripper.fingers):
                row = []
                for m, module in enumerate(finger.modules):
                    joint = module.joint
                    label = f"{finger.name} joint {m}"
                    if joint.printed:
                        e = float(joint.nominal_value)
                        value = gui.add_number(f"{label} E (MPa)", round(e / 1e6, 4), step=0.01)
                        infill = gui.add_slider(f"{label} {cat.setting_name} (%)", min=lo, max=hi, step=0.5,
                                                initial_value=float(np.clip(self._setting(e, lo), lo, hi)))
                        row.append(("E", value, infill))
                    else:
                        row.append(("k", gui.add_number(f"{label} stiffness (N*m/rad)",
                                                        float(joint.nominal_value), step=1e-3), None))
                self._joint_inputs.append(row)
        with gui.add_folder("Load and model", expand_by_default=False):
            self._tip_force = gui.add_vector3("tip force (N)", (0.0, 0.0, 0.0), step=0.1, disabled=model.is_scene,
                                              hint="a dead force at every fingertip, palm frame (designs with contact "
                                                   "off only)")
            self._strain = gui.add_dropdown("strain model", STRAIN_MODELS, initial_value=STRAIN_MODELS[0])
            self._order = gui.add_number("pieces / degree", 2, step=1)
        with gui.add_folder("Display", expand_by_default=False):
            self._show_ellipsoid = gui.add_checkbox("fingertip ellipsoids", False)
            self._ellipsoid = gui.add_dropdown("ellipsoid", ELLIPSOIDS, initial_value=ELLIPSOIDS[0])
            self._force_scale = gui.add_slider("force scale (mm/N)", min=0.1, max=10.0, step=0.1, initial_value=1.0)
        with gui.add_folder("Files", expand_by_default=False):
            self._save_as = gui.add_text("save design as", str(self.out_dir / f"{self.name}-edited.toml"))
            save = gui.add_button("Save design")
            self._export_dir = gui.add_text("export folder", str(self.out_dir / f"{self.name}-export"))
            stl, tmf, mjcf = gui.add_button("Export STL"), gui.add_button("Export 3MF"), gui.add_button("Export MJCF")
            self._files = gui.add_markdown("")
        for handle in (self._control, self._tension, self._travel, self._contact, self._tip_force, self._strain,
                       self._order, self._show_ellipsoid, self._ellipsoid):
            handle.on_update(self._changed)
        self._force_scale.on_update(lambda event: self._show(self.last_frame) if event.client is not None else None)
        for f, row in enumerate(self._joint_inputs):
            for m, (kind, value, infill) in enumerate(row):
                value.on_update(self._modulus_changed(value, infill))
                if infill is not None:
                    infill.on_update(self._infill_changed(value, infill))
        self._play.on_click(lambda _: threading.Thread(target=self.play, daemon=True).start())
        save.on_click(lambda _: self._write(self.save_design))
        stl.on_click(lambda _: self._write(lambda: self.export("stl")))
        tmf.on_click(lambda _: self._write(lambda: self.export("3mf")))
        mjcf.on_click(lambda _: self._write(lambda: self.export("mjcf")))

    def _setting(self, modulus: float, default: float) -> float:
        try:
            return float(self.model.catalogue.setting_for(modulus))
        except DesignError:
            return default

    def _modulus_changed(self, value, infill) -> Callable:
        def changed(event) -> None:
            if event.client is None:
                return
            if infill is not None:
                try:
                    infill.value = float(np.clip(self.model.catalogue.setting_for(float(value.value) * 1e6),
                                                 infill.min, infill.max))
                except (DesignError, TypeError, ValueError):
                    pass  # a modulus outside the catalogue: the model says whether it is a valid one
            self._changed(event)

        return changed

    def _infill_changed(self, value, infill) -> Callable:
        def changed(event) -> None:
            if event.client is None:
                return
            value.value = round(float(self.model.catalogue.modulus(float(infill.value))) / 1e6, 4)
            self._changed(event)

        return changed

    def controls(self) -> Controls:
        """The page's controls as :class:`Controls` (values as typed: the model checks them)."""
        values = tuple(tuple((v.value * 1e6 if kind == "E" else v.value) for kind, v, _ in row)
                       for row in self._joint_inputs)
        order = self._order.value
        return Controls(control=self._control.value, tension=self._tension.value, travel=self._travel.value / 1e3,
                        joint_values=values, tip_force=tuple(self._tip_force.value),
                        strain_model=self._strain.value,
                        strain_order=int(order) if float(order).is_integer() else order,
                        ellipsoid=self._ellipsoid.value if self._show_ellipsoid.value else "",
                        contact=bool(self._contact.value))

    def _changed(self, event) -> None:
        if event.client is None or self._playing:
            return
        self.request(self.controls())

    def request(self, controls: Controls) -> None:
        """Ask for an update (the worker computes only the latest request)."""
        with self._lock:
            self._pending = controls
            self._wake.notify_all()

    def _run(self) -> None:
        while True:
            with self._lock:
                while self._pending is None and not self._closed:
                    self._wake.wait()
                if self._closed:
                    return
                controls, self._pending = self._pending, None
            try:
                self._apply(controls)
            except Exception as err:  # noqa: BLE001 - shown on the page; the worker must keep serving
                self._readout.content = (f"status: **failed**: {type(err).__name__}: {err}; showing the last good "
                                         "shape\n\n" + self._readout_text(self.last_frame).split("\n", 1)[1])

    def _apply(self, controls: Controls) -> ViewFrame:
        with self._solving:
            frame = self.model.update(controls)
            self._show(frame)
        return frame

    def play(self) -> None:
        """Animate the motor from zero to the control's value (its maximum if at zero)."""
        if self._playing:
            return
        self._playing = True
        try:
            base = self.controls()
            travel = base.control == "travel"
            top = base.travel if travel else base.tension
            if top <= 0:
                top = self.model.travel_max if travel else self.model.tension_max
            with self._solving:
                self.model.reset()  # a closing from rest (a scene's friction follows the path)
            start = time.perf_counter()
            for k in range(1, PLAY_FRAMES + 1):
                value = top * k / PLAY_FRAMES
                frame = self._apply(Controls(**{**base.__dict__, ("travel" if travel else "tension"): value}))
                if not frame.ok:
                    break
                (self._travel if travel else self._tension).value = round(1e3 * value, 3) if travel else round(value, 2)
                time.sleep(max(0.0, start + PLAY_SECONDS * k / PLAY_FRAMES - time.perf_counter()))
        finally:
            self._playing = False

    # ------------------------------------------------------------------ files
    def _write(self, action: Callable[[], list]) -> None:
        try:
            paths = action()
            self._files.content = "wrote " + ", ".join(f"`{p}`" for p in paths)
        except (DesignError, OutputError, MissingDependencyError, OSError) as err:
            self._files.content = f"error: {err}"

    def save_design(self) -> list[Path]:
        """Write the edited design (the last good controls) to the *save design as* path."""
        from ..export import writing
        from ..io.design import dump_design

        path = Path(self._save_as.value)
        gripper = self.model.edited()
        text = dump_design(gripper, f"edited in softrigid view from {self.name}")
        with writing(path):
            path.write_text(text, encoding="utf-8")
        return [path]

    def export(self, fmt: str) -> list[Path]:
        """Export the edited design (``"stl"``, ``"3mf"`` or ``"mjcf"``) into the export folder."""
        from .. import export as ex
        from ..export import output_dir

        out = output_dir(Path(self._export_dir.value))
        gripper = self.model.edited()
        if fmt == "stl":
            return [Path(p) for p in ex.export_stl(gripper, out)]
        if fmt == "3mf":
            cat = self.model.catalogue
            return [Path(ex.export_3mf(gripper, out, joint_infill=lambda e: float(cat.setting_for(e))))]
        return [Path(ex.export_mjcf(gripper, out / f"{self.name}.xml"))]


def serve(model: ViewModel, host: str, port: int, name: str, open_browser: bool, echo: Callable[[str], None]) -> None:
    """Start the viewer, print its URL (the first line), open a browser, serve until Ctrl-C."""
    viewer = Viewer(model, host, port, name)
    echo(viewer.url)
    if open_browser:
        import webbrowser

        webbrowser.open(viewer.url)
    try:
        while True:
            time.sleep(3600.0)
    except KeyboardInterrupt:
        pass
    finally:
        viewer.close()


__all__ = ["Viewer", "serve", "COLORS"]

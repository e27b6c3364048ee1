"""Meshcat playback of closed-loop results: live in a browser, or one self-contained HTML.

The robot's own visual meshes (``package://`` URIs resolved, example-robot-data
included) move along the run; the desired path is a red ribbon on the ground, the actual
path a narrower blue ribbon on top of it (widths ∝ the scene's size, :data:`PATH_WIDTH`),
the desired reference point a small green ball, and the constraint force λ an orange
arrow along the first constraint row's direction (length ∝ λ).  Joints that the run
locked are drawn at the robot's reference pose (:func:`display_locks`: tiago's arm
tucked, as PAL's ``home`` motion holds it) where the run locked them at 0.  Meshcat is an optional
dependency (``pip install 'nhmf[viz]'``); it is imported here only.

Offline export builds a ``meshcat.animation.Animation`` (frames at ``fps``) and writes
``static_html()``: the viewer script is inlined, the meshes are embedded, and the file
opens without any server or network.  The number of frames is recorded in the page as
``<meta name="nhmf-frames" content="N">``.  To keep the page small, the base carries the
robot (one node): a geometry gets keyframes only if it moves relative to the base, and a
track keeps only the keyframes that linear interpolation between its neighbours does not
reproduce within :data:`KEYFRAME_TOLERANCE` (so slow or straight motion needs few).

The Meshcat server is an implementation detail of the export: its "open the visualizer
at ..." message is not printed (a live viewer's URL is :attr:`Playback.url`).  The camera
frames the box of the whole path and the robot on it (:attr:`Playback.camera`), the same
in a live viewer (``--view``) and in the page (``--html``).
"""

from __future__ import annotations

import contextlib
import io
import signal
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from ._files import atomic_write
from .errors import MissingExtraError, SettingError, ShapeError
from .model import PlanarBaseModel
from .results import Results

#: Largest error of a dropped keyframe against the interpolation of the kept ones:
#: position [m], rotation [rad] (≈ 0.3°), scale (the λ arrow's length, [m]).
KEYFRAME_TOLERANCE = {"position": 1e-3, "rotation": 5e-3, "scale": 1e-3}

#: Ribbon widths of the desired and the actual path, as fractions of the scene's size
#: (the diagonal of the path's and the robot's box), at least 2 cm and 1 cm.
PATH_WIDTH = {"desired": 0.012, "actual": 0.005}

#: Meshcat's default camera: vertical field of view [deg]; the framing assumes a 4:3 view
#: (800 × 600) and fits within it, so a wider window only adds room at the sides.
CAMERA_FOV_DEG, CAMERA_ASPECT = 75.0, 4.0 / 3.0

#: Reference poses (joint -> value, rad or m) drawn for joints that a run locked at 0.
#: TIAGo: PAL's ``home`` motion (tiago_bringup's play_motion ``home``: torso 0.15 m, the
#: arm tucked beside the torso); the dynamics fold the arm where the run locked it.
REFERENCE_POSES: dict[str, dict[str, float]] = {
    "tiago": {
        "torso_lift_joint": 0.15,
        "arm_1_joint": 0.20,
        "arm_2_joint": -1.34,
        "arm_3_joint": -0.20,
        "arm_4_joint": 1.94,
        "arm_5_joint": -1.57,
        "arm_6_joint": 1.37,
        "arm_7_joint": 0.0,
    },
}


def _meshcat() -> Any:
    try:
        import meshcat
        import meshcat.animation
        import meshcat.geometry
        import meshcat.transformations
    except ImportError as exc:
        raise MissingExtraError("meshcat", "viz") from exc
    return meshcat


def display_locks(full: Any, locked: dict[str, float]) -> dict[str, float]:
    """The values at which playback draws the locked joints of ``full`` (a Pinocchio model).

    A joint locked at a non-zero value is drawn there.  A joint locked at 0 (the default
    of ``--base-only`` and of ``keep``) is drawn at the robot's reference pose: the value of
    :data:`REFERENCE_POSES` for a model that has every joint of a pose, else 0 clamped into
    the joint's URDF limits (so a joint whose range excludes 0 is drawn at its limit).
    """
    pose: dict[str, float] = {}
    names = set(full.names)
    for ref in REFERENCE_POSES.values():
        if set(ref) <= names:
            pose.update(ref)
    out: dict[str, float] = {}
    for name, value in locked.items():
        if value != 0.0 or name not in names:
            out[name] = value
            continue
        jid = full.getJointId(name)
        jm = full.joints[jid]
        if name in pose:
            out[name] = pose[name]
        elif jm.nq == 1:
            lo = float(full.lowerPositionLimit[jm.idx_q])
            hi = float(full.upperPositionLimit[jm.idx_q])
            out[name] = float(np.clip(0.0, lo, hi)) if lo <= hi else 0.0
        else:
            out[name] = 0.0
    return out


def visual_model(robot: PlanarBaseModel, package_dirs: list[str] | None = None) -> tuple[Any, Any]:
    """(Pinocchio model, visual GeometryModel) of ``robot``, built as :func:`nhmf.model.load`
    does, its locked joints at :func:`display_locks`."""
    import pinocchio as pin

    from .model import lock_reference, planar_base
    from .robots import package_dirs as default_dirs

    if robot.source is None:
        raise SettingError("playback needs a model loaded from a URDF file")
    urdf = str(robot.source)
    if robot.description is not None:  # meshes resolved, confined, checked: absolute paths
        urdf = str(robot.description.with_resolved_meshes(package_dirs))
    dirs = default_dirs([str(d) for d in package_dirs or []])
    full = pin.buildModelFromUrdf(urdf)
    try:
        geom = pin.buildGeomFromUrdf(full, urdf, pin.GeometryType.VISUAL, package_dirs=dirs)
    except (ValueError, RuntimeError) as exc:  # a mesh its loader cannot read
        from .errors import UrdfError

        lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
        said = [ln for ln in lines if not ln.startswith(("From file", "in function", "at line"))]
        first = (said or lines or ["unreadable"])[0].removeprefix("message: ")
        raise UrdfError(
            str(robot.source), f"a visual mesh cannot be read for playback ({first.strip()})"
        ) from None
    if robot.locked:
        ids, ref = lock_reference(full, display_locks(full, robot.locked))
        full, geom = pin.buildReducedModel(full, geom, ids, ref)
    base, frame = planar_base()
    model, gmodel = pin.appendModel(
        base, full, pin.GeometryModel(), geom, frame, pin.SE3.Identity()
    )
    if model.nq != robot.model.nq or list(model.names) != list(robot.model.names):
        raise SettingError(
            f"the visual model of {robot.name} does not match its dynamic model: joints "
            f"{list(model.names)[1:]} (nq = {model.nq}) vs {list(robot.model.names)[1:]} (nq = {robot.model.nq})"
        )
    return model, gmodel


class Playback:
    """A Meshcat scene of ``results`` on ``robot`` (see the module docstring).

    ``robot`` is the model the run used, a :class:`nhmf.robot.Robot`, ``None`` (the
    model of ``results.meta``, :func:`robot_of`), or the run's URDF itself — as a path
    or name, or a model loaded from it with other joints free (``model.load(urdf)``):
    it is then reduced to the run's coordinates and locks, as :func:`robot_of` does.
    Any other model whose coordinates differ from the results' is a ``ShapeError``.

    Starts (or, with ``zmq_url``, reuses) a Meshcat server on loopback; :meth:`close`
    ends a server it started.  Use as a context manager.
    """

    def __init__(
        self,
        robot: PlanarBaseModel | str | Path | Any | None,
        results: Results,
        *,
        package_dirs: list[str] | None = None,
        zmq_url: str | None = None,
        force_scale: float = 0.05,
    ) -> None:
        from .robot import Robot

        if isinstance(robot, Robot):  # the robot read once: its model and mesh folders
            package_dirs = package_dirs or list(robot.options.package_dirs) or None
            robot = robot.model
        if robot is None:
            robot = robot_of(results)
        elif isinstance(robot, (str, Path)):
            robot = robot_of(results, source=robot)
        elif robot.n != results.q.shape[1] and _same_file(robot.source, results.meta):
            robot = robot_of(results, source=robot.source)
        if results.t.size == 0:
            raise SettingError("the results hold no samples: nothing to play")
        if results.q.shape[1] != robot.n:
            raise ShapeError(
                f"results.q (from {results.meta.get('robot', '?')}) for {robot.name}",
                (results.t.size, robot.n),
                results.q.shape,
            )
        mc = _meshcat()
        from pinocchio.visualize import MeshcatVisualizer

        self.robot, self.results = robot, results
        self.force_scale = float(force_scale)
        self.model, self.gmodel = visual_model(robot, package_dirs)
        self.data, self.gdata = self.model.createData(), self.gmodel.createData()
        try:
            with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints its URL
                self.vis = mc.Visualizer(zmq_url=zmq_url)
        except Exception as exc:  # the server subprocess could not start
            raise SettingError(f"could not start or reach a Meshcat server ({exc})") from exc
        self._owns_server = zmq_url is None
        try:
            # no collision model: its (hidden) copy of every mesh doubled the page
            self.viz = MeshcatVisualizer(self.model, None, self.gmodel)
            with contextlib.redirect_stdout(io.StringIO()):
                self.viz.initViewer(viewer=self.vis)
                self.viz.loadViewerModel(rootNodeName="nhmf/robot")
            self._base_joint = self.model.frames[self.model.getFrameId("planar_base")].parentJoint
            self._scene()
        except BaseException:
            self.close()  # do not leave a server process behind
            raise

    @property
    def url(self) -> str:
        """The viewer's URL."""
        return str(self.vis.url())

    def _scene(self) -> None:
        mc = _meshcat()
        g = mc.geometry
        r = self.results
        finite = [p[np.all(np.isfinite(p[:, :2]), axis=1), :2] for p in (r.q, r.q_d)]
        xy = np.vstack([f for f in finite if f.size] or [np.zeros((1, 2))])
        rel = self._relative(0)
        rel.pop("nhmf/robot")  # the base's own pose in the world
        # the robot's reach from its base and its height, at the first sample
        reach = max((float(np.linalg.norm(T[:2, 3])) for T in rel.values()), default=0.0)
        height = max((float(T[2, 3]) for T in rel.values()), default=0.0)
        reach, height = max(reach, 0.1), max(height, 0.1)
        lo = np.append(xy.min(axis=0) - reach, 0.0)
        hi = np.append(xy.max(axis=0) + reach, height)
        centre = 0.5 * (lo + hi)
        self.vis["nhmf"].set_transform(
            mc.transformations.translation_matrix([-centre[0], -centre[1], 0.0])
        )
        size = float(np.linalg.norm(hi - lo))
        for name, pts, color, z in (
            ("desired", r.q_d, 0xD62728, 0.004),
            ("actual", r.q, 0x1F77B4, 0.008),
        ):
            finite_pts = pts[np.all(np.isfinite(pts[:, :2]), axis=1), :2]
            width = max(PATH_WIDTH[name] * size, 0.02 if name == "desired" else 0.01)
            ribbon = _ribbon(finite_pts, width, z)
            if ribbon is not None:
                self.vis[f"nhmf/path/{name}"].set_object(
                    g.TriangularMeshGeometry(*ribbon), g.MeshBasicMaterial(color=color)
                )
        self.vis["nhmf/desired_point"].set_object(
            g.Sphere(max(0.04, 0.01 * size)), g.MeshLambertMaterial(color=0x2CA02C)
        )
        self.vis["nhmf/lambda"].set_object(
            g.Cylinder(1.0, 0.015), g.MeshLambertMaterial(color=0xFF7F0E)
        )
        self._static: dict[str, np.ndarray] = {}  # the robot's nodes that never move
        step = max(1, len(xy) // 500)
        self._camera(xy[::step] - centre[:2], reach, height)

    def _camera(self, xy: np.ndarray, reach: float, height: float) -> None:
        r"""Frame the whole path ``xy`` (k × 2, in the scene's frame, whose origin is the
        middle of the path's box) and the robot anywhere on it (a cylinder of radius
        ``reach`` and ``height`` [m] about each point, 12 points around) in Meshcat's
        default camera.

        The camera looks at the box's centre from a fixed direction (azimuth −60°,
        elevation 30°) from the distance

        .. math::

            d = 1.08 \max_{p} \Big(z_p + \max\big(\tfrac{|x_p|}{\tan(\phi_h/2)},
            \tfrac{|y_p|}{\tan(\phi_v/2)}\big)\Big)

        over the points p of those cylinders, in camera coordinates (x right, y up, z
        towards the eye) relative to the target (the box's centre at half the robot's
        height), with the vertical field of view φ_v = :data:`CAMERA_FOV_DEG` and φ_h from
        :data:`CAMERA_ASPECT`: the path and the robot fill the view, so a small robot on a
        short path is not a speck.
        """
        azimuth, elevation = np.radians(-60.0), np.radians(30.0)
        back = np.array(
            [
                np.cos(elevation) * np.cos(azimuth),
                np.cos(elevation) * np.sin(azimuth),
                np.sin(elevation),
            ]
        )  # from the target towards the eye
        right = np.cross([0.0, 0.0, 1.0], back)
        right /= np.linalg.norm(right)
        up = np.cross(back, right)
        target = np.array([0.0, 0.0, 0.5 * height])
        tan_v = np.tan(np.radians(CAMERA_FOV_DEG) / 2)
        tan_h = tan_v * CAMERA_ASPECT
        ring = reach * np.array([[np.cos(a), np.sin(a)] for a in np.linspace(0, 2 * np.pi, 12)])
        around = (xy[:, None, :] + ring[None, :, :]).reshape(-1, 2)
        pts = np.vstack([np.column_stack([around, np.full(len(around), z)]) for z in (0.0, height)])
        pts -= target
        x, y, z = np.abs(pts @ right), np.abs(pts @ up), pts @ back
        distance = max(1.08 * float(np.max(z + np.maximum(x / tan_h, y / tan_v))), 0.5)
        eye = target + distance * back
        #: (eye, target) in the scene's frame, whose origin is the path's middle
        self.camera = (eye, target)
        tf = _meshcat().transformations
        self.vis["/Cameras/default"].set_transform(tf.translation_matrix(target))
        # the camera hangs under .../rotated (x by +90°: y up); its orbit target is the
        # origin of /Cameras/default
        offset = eye - target
        cam = self.vis["/Cameras/default/rotated/<object>"]
        cam.set_property("position", [float(offset[0]), float(offset[2]), float(-offset[1])])
        cam.set_property("far", float(max(100.0, 4.0 * distance)))

    def _relative(self, i: int) -> dict[str, np.ndarray]:
        """Transforms of the robot's geometries relative to its base at sample i (with
        ``meshScale``), and the base's own transform under ``"nhmf/robot"``."""
        import pinocchio as pin

        q_pin, _ = self.robot.to_pinocchio(self.results.q[i])
        pin.forwardKinematics(self.model, self.data, q_pin)
        pin.updateGeometryPlacements(self.model, self.data, self.gmodel, self.gdata)
        base = self.data.oMi[self._base_joint]
        inv = base.inverse()
        out = {"nhmf/robot": base.homogeneous.copy()}
        for obj in self.gmodel.geometryObjects:
            T = (inv * self.gdata.oMg[self.gmodel.getGeometryId(obj.name)]).homogeneous.copy()
            T[:3, :3] = T[:3, :3] @ np.diag(obj.meshScale)
            out[self.viz.getViewerNodeName(obj, pin.GeometryType.VISUAL)] = T
        return out

    def _pose(self, i: int) -> dict[str, np.ndarray]:
        """Transforms of every node at sample i (robot geometries relative to the base)."""
        tf = _meshcat().transformations
        r = self.results
        out = self._relative(i)
        qd = r.q_d[i] if np.all(np.isfinite(r.q_d[i, :2])) else r.q[i]
        out["nhmf/desired_point"] = tf.translation_matrix([qd[0], qd[1], 0.05])
        lam = float(r.lambda_[i, 0]) if r.lambda_.size else 0.0
        axis = r.meta.get("lambda_axis_body", [1.0, 0.0])  # J's first row, base frame
        c, s = np.cos(r.q[i, 2]), np.sin(r.q[i, 2])
        normal = np.array([c * axis[0] - s * axis[1], s * axis[0] + c * axis[1], 0.0])
        length = max(abs(lam) * self.force_scale, 1e-6)
        direction = np.sign(lam) * normal if lam else normal
        # meshcat cylinders run along their local y axis
        angle = np.arctan2(direction[1], direction[0]) - np.pi / 2
        T = tf.translation_matrix(
            [r.q[i, 0] + 0.5 * length * direction[0], r.q[i, 1] + 0.5 * length * direction[1], 0.3]
        )
        T = T @ tf.rotation_matrix(angle, [0, 0, 1]) @ np.diag([1.0, length, 1.0, 1.0])
        out["nhmf/lambda"] = T
        return out

    def frames(self, fps: float) -> np.ndarray:
        """Sample indices of the frames at ``fps`` over the run."""
        if not fps > 0:
            raise SettingError(f"fps must be > 0, got {fps!r}")
        times = np.arange(0.0, self.results.t[-1] + 1e-9, 1.0 / fps)
        return np.array([self.results.index_at(float(t)) for t in times], dtype=int)

    def _tracks(self, fps: float) -> tuple[dict[str, np.ndarray], dict[str, dict[str, Any]]]:
        """(static transforms, animated tracks) over the frames at ``fps``.

        A node is static if its transform never changes (to 1e-9); an animated node's
        tracks are ``position`` (k × 3), ``quaternion`` (k × 4, x y z w, sign-continuous),
        ``scale`` (k × 3) and ``keys`` (the frame numbers kept, see :func:`_keep`).
        """
        poses = [self._pose(int(i)) for i in self.frames(fps)]
        static: dict[str, np.ndarray] = {}
        tracks: dict[str, dict[str, Any]] = {}
        for node in poses[0]:
            Ts = np.array([p[node] for p in poses])
            if np.max(np.abs(Ts - Ts[0])) < 1e-9:
                static[node] = Ts[0]
                continue
            pos = Ts[:, :3, 3]
            scale = np.linalg.norm(Ts[:, :3, :3], axis=1)  # column norms
            quat = np.array([_quaternion(T[:3, :3] / s) for T, s in zip(Ts, scale, strict=True)])
            for k in range(1, len(quat)):  # the same hemisphere as the previous one
                if quat[k] @ quat[k - 1] < 0:
                    quat[k] = -quat[k]
            keys = _keep(pos, quat, scale)
            tracks[node] = {"position": pos, "quaternion": quat, "scale": scale, "keys": keys}
        return static, tracks

    def shared_meshes(self) -> dict[str, list[str]]:
        """Viewer nodes whose geometry is another node's: the first node of each mesh file
        (same file, colour and material) -> the other nodes that show it (e.g. tiago's two
        wheels, its four caster wheels).  :meth:`write_html` embeds each file once."""
        import os

        import pinocchio as pin

        groups: dict[tuple[Any, ...], list[str]] = {}
        for obj in self.gmodel.geometryObjects:
            mesh = str(obj.meshPath)
            if not os.path.isfile(mesh):  # a primitive (BOX, CYLINDER, ...): small
                continue
            key = (
                os.path.realpath(mesh),
                tuple(np.round(np.asarray(obj.meshColor, dtype=float), 6)),
                bool(obj.overrideMaterial),
                str(getattr(obj, "meshTexturePath", "")),
            )
            node = self.viz.getViewerNodeName(obj, pin.GeometryType.VISUAL)
            groups.setdefault(key, []).append(node)
        return {nodes[0]: nodes[1:] for nodes in groups.values() if len(nodes) > 1}

    def write_html(self, path: str | Path, *, fps: float = 30.0) -> Path:
        """Write one self-contained HTML file with the animation (frames at ``fps``).

        A mesh file shown by several nodes is embedded once (:meth:`shared_meshes`): the
        page's script gives the other nodes a copy that shares the first one's geometry.
        """
        import pinocchio as pin

        n = len(self.frames(fps))
        shared = self.shared_meshes()
        copies = {node for nodes in shared.values() for node in nodes}
        for node in copies:  # their geometry comes from the first node, in the page
            self.vis[node].delete()
        try:
            html = self._static_html(fps)
        finally:  # a live viewer (--view after --html) shows every node again
            for obj in self.gmodel.geometryObjects:
                if self.viz.getViewerNodeName(obj, pin.GeometryType.VISUAL) in copies:
                    with contextlib.redirect_stdout(io.StringIO()):
                        self.viz.loadViewerGeometryObject(obj, pin.GeometryType.VISUAL)
        tag = f'<meta name="nhmf-frames" content="{n}">'
        html = html.replace("<head>", "<head>" + tag, 1) if "<head>" in html else tag + html
        script = _share_script(
            {
                self.vis[a].path.lower(): [self.vis[b].path.lower() for b in bs]
                for a, bs in shared.items()
            }
        )
        html = (
            html.replace("</body>", script + "</body>", 1) if "</body>" in html else html + script
        )
        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        return atomic_write(p, html)  # a unique temporary name, removed on any failure

    def _static_html(self, fps: float) -> str:
        """The Meshcat page of the scene with the animation at ``fps``."""
        mc = _meshcat()
        static, tracks = self._tracks(fps)
        for node, T in static.items():
            self.vis[node].set_transform(T)
        anim = mc.animation.Animation(default_framerate=fps)
        for node, tr in tracks.items():
            self.vis[node].set_transform(np.diag([*tr["scale"][0], 1.0]))
            clip = anim.at_frame(self.vis, 0)[node].get_clip()
            keys = [int(k) for k in tr["keys"]]
            for name, jstype, values in (
                ("position", "vector3", tr["position"]),
                ("quaternion", "quaternion", tr["quaternion"]),
                ("scale", "vector3", tr["scale"]),
            ):
                vals = values[keys]
                if name == "scale" and np.max(np.abs(vals - 1.0)) < 1e-9:
                    continue  # the static transform holds it
                track = mc.animation.AnimationTrack(name, jstype)
                track.frames = keys
                track.values = [[round(float(v), 6) for v in row] for row in vals]
                clip.tracks[name] = track
        self.vis.set_animation(anim, play=True, repetitions=1)
        return str(self.vis.static_html())

    def play(self, *, speed: float = 1.0, fps: float = 30.0, hold: bool = False) -> None:
        """Play in real time (× ``speed``) in the open viewer; Ctrl-C stops cleanly.

        With ``hold``, the viewer keeps serving after the last frame until Ctrl-C (or
        SIGTERM), and says so on the terminal.
        """
        if not speed > 0:
            raise SettingError(f"speed must be > 0, got {speed!r}")
        period = 1.0 / (fps * speed)
        previous = None
        if hold and threading.current_thread() is threading.main_thread():
            previous = signal.signal(signal.SIGTERM, _interrupt)  # ends as Ctrl-C does
        try:
            sent: dict[str, np.ndarray] = {}
            for i in self.frames(fps):
                start = time.perf_counter()
                for node, T in self._pose(int(i)).items():
                    if node not in sent or not np.array_equal(sent[node], T):
                        self.vis[node].set_transform(T)  # only what moved
                        sent[node] = T
                time.sleep(max(0.0, period - (time.perf_counter() - start)))
            if hold:
                print(
                    f"playback finished; the viewer stays at {self.url} (Ctrl-C to stop)",
                    flush=True,
                )
                while True:
                    time.sleep(3600)
        except KeyboardInterrupt:
            pass
        finally:
            if previous is not None:
                signal.signal(signal.SIGTERM, previous)

    def close(self) -> None:
        """End the Meshcat server this playback started."""
        proc = getattr(getattr(self.vis, "window", None), "server_proc", None)
        if self._owns_server and proc is not None:
            proc.kill()
            proc.wait()

    def __enter__(self) -> Playback:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _share_script(shared: dict[str, list[str]]) -> str:
    """A page script that, once the viewer has built the node ``source`` of each entry of
    ``shared`` (Meshcat paths), gives each of its ``copies`` a three.js clone of it (a clone
    shares the geometry and the material)."""
    import json

    if not shared:
        return ""
    pairs = json.dumps([[a, b] for a, b in shared.items()])
    return (
        '<script id="nhmf-shared-meshes">(function () {\n'
        f"  var shared = {pairs};\n"
        "  function split(path) {\n"
        '    return path.split("/").filter(function (x) { return x.length > 0; });\n'
        "  }\n"
        "  function object(path) {\n"
        '    return viewer.scene_tree.find(split(path).concat(["<object>"])).object;\n'
        "  }\n"
        "  function built(path) {\n"
        "    var o = object(path);\n"
        '    return !(o.type === "Group" && o.children.length === 0);\n'
        "  }\n"
        "  var timer = setInterval(function () {\n"
        "    if (!shared.every(function (s) { return built(s[0]); })) return;\n"
        "    clearInterval(timer);\n"
        "    shared.forEach(function (s) {\n"
        "      var source = object(s[0]);\n"
        "      s[1].forEach(function (p) { viewer.set_object(split(p), source.clone()); });\n"
        "    });\n"
        "    viewer.set_dirty();\n"
        "  }, 20);\n"
        "})();</script>"
    )


def _ribbon(
    xy: np.ndarray, width: float, z: float, *, max_points: int = 2000
) -> tuple[np.ndarray, np.ndarray] | None:
    """(vertices, faces) of a flat strip of ``width`` [m] at height ``z`` along the path
    ``xy`` (k × 2; consecutive repeats dropped, at most ``max_points`` kept): a line that
    a browser draws wider than one pixel (WebGL ignores a line's width)."""
    if len(xy) < 2:
        return None
    step = max(1, int(np.ceil(len(xy) / max_points)))
    pts = np.vstack([xy[::step], xy[-1:]])
    keep = np.append(True, np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-9)
    pts = pts[keep]
    if len(pts) < 2:
        return None
    tangent = np.gradient(pts, axis=0)
    tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-12)
    normal = np.column_stack([-tangent[:, 1], tangent[:, 0]])
    left, right = pts + 0.5 * width * normal, pts - 0.5 * width * normal
    k = len(pts)
    vertices = np.zeros((2 * k, 3), dtype=np.float32)
    vertices[0::2, :2], vertices[1::2, :2], vertices[:, 2] = left, right, z
    i = np.arange(k - 1)
    faces = np.vstack(
        [
            np.column_stack([2 * i, 2 * i + 1, 2 * i + 2]),
            np.column_stack([2 * i + 1, 2 * i + 3, 2 * i + 2]),
        ]
    ).astype(np.uint32)
    return vertices, faces


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def _quaternion(R: np.ndarray) -> np.ndarray:
    """The unit quaternion (x, y, z, w) of a rotation matrix (three.js order)."""
    import pinocchio as pin

    return np.asarray(pin.Quaternion(np.ascontiguousarray(R)).normalized().coeffs(), dtype=float)


def _keep(pos: np.ndarray, quat: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """Frame numbers whose keyframes are needed: a frame is dropped while linear
    interpolation between the kept frames around it (normalised for the quaternion, as
    three.js's slerp within :data:`KEYFRAME_TOLERANCE`) reproduces every frame between."""
    n = len(pos)
    tol = KEYFRAME_TOLERANCE
    keep = [0]
    a = 0
    while a < n - 1:
        b = a + 1
        while b + 1 < n:  # try to reach b + 1 from a
            c = b + 1
            w = (np.arange(a + 1, c) - a)[:, None] / (c - a)
            p = (1 - w) * pos[a] + w * pos[c]
            s = (1 - w) * scale[a] + w * scale[c]
            q = (1 - w) * quat[a] + w * quat[c]
            q /= np.linalg.norm(q, axis=1, keepdims=True)
            dp = np.max(np.linalg.norm(p - pos[a + 1 : c], axis=1))
            ds = np.max(np.abs(s - scale[a + 1 : c]))
            dq = np.max(2 * np.linalg.norm(q - quat[a + 1 : c], axis=1))
            if dp > tol["position"] or ds > tol["scale"] or dq > tol["rotation"]:
                break
            b = c
        keep.append(b)
        a = b
    return np.array(keep, dtype=int)


def _same_file(source: Path | str | None, meta: dict[str, Any]) -> bool:
    """Whether ``source`` is the URDF that ``meta["robot"]`` names (path or SHA-256)."""
    import hashlib

    if source is None or not meta.get("robot"):
        return False
    try:
        if Path(source).resolve() == Path(meta["robot"]).resolve():
            return True
        digest = meta.get("robot_sha256")
        return bool(digest) and hashlib.sha256(Path(source).read_bytes()).hexdigest() == digest
    except OSError:
        return False


def robot_of(results: Results, *, source: str | Path | None = None) -> PlanarBaseModel:
    """The model a results object was produced on: ``meta["robot"]`` (or ``source``, a
    URDF path or robot name) with the run's free joints (``meta["coordinates"]``) and
    its locks (``meta["locked"]``)."""
    from .model import load

    meta = results.meta
    robot = source if source is not None else meta.get("robot")
    if not robot:
        raise SettingError("results.meta has no 'robot': pass the model explicitly")
    keep = list(meta.get("coordinates", [])[3:])
    locked = {k: v for k, v in meta.get("locked", {}).items() if v != 0.0}
    return load(robot, keep=keep, lock=locked or None)

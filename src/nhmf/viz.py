"""Meshcat playback of closed-loop results: live in a browser, or one self-contained HTML.

The robot's own visual meshes (``package://`` URIs resolved, example-robot-data
included) move along the run; the desired path is a grey line, the actual path a blue
line, the desired reference point a small green ball, and the constraint force λ an
orange arrow along the first constraint row's direction (length ∝ λ).  Meshcat is an optional
dependency (``pip install 'nhmf[viz]'``); it is imported here only.

Offline export builds a ``meshcat.animation.Animation`` (keyframes at ``fps``) and writes
``static_html()``: the viewer script is inlined, the meshes are embedded, and the file
opens without any server or network.  The number of frames is recorded in the page as
``<meta name="nhmf-frames" content="N">``.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from ._files import atomic_write
from .errors import MissingExtraError, SettingError, ShapeError
from .model import PlanarBaseModel
from .simulate import Results


def _meshcat() -> Any:
    try:
        import meshcat
        import meshcat.animation
        import meshcat.geometry
        import meshcat.transformations
    except ImportError as exc:
        raise MissingExtraError("meshcat", "viz") from exc
    return meshcat


def visual_model(robot: PlanarBaseModel, package_dirs: list[str] | None = None) -> tuple[Any, Any]:
    """(Pinocchio model, visual GeometryModel) of ``robot``, built as :func:`nhmf.model.load` does."""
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
    geom = pin.buildGeomFromUrdf(full, urdf, pin.GeometryType.VISUAL, package_dirs=dirs)
    if robot.locked:
        ids, ref = lock_reference(full, robot.locked)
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

    Starts (or, with ``zmq_url``, reuses) a Meshcat server on loopback; :meth:`close`
    ends a server it started.  Use as a context manager.
    """

    def __init__(
        self,
        robot: PlanarBaseModel,
        results: Results,
        *,
        package_dirs: list[str] | None = None,
        zmq_url: str | None = None,
        force_scale: float = 0.05,
    ) -> None:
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
            self.vis = mc.Visualizer(zmq_url=zmq_url)
        except Exception as exc:  # the server subprocess could not start
            raise SettingError(f"could not start or reach a Meshcat server ({exc})") from exc
        self._owns_server = zmq_url is None
        try:
            self.viz = MeshcatVisualizer(self.model, self.gmodel, self.gmodel)
            self.viz.initViewer(viewer=self.vis)
            self.viz.loadViewerModel(rootNodeName="nhmf/robot")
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
        centre = 0.5 * (np.nanmin(r.q[:, :2], axis=0) + np.nanmax(r.q[:, :2], axis=0))
        self.vis["nhmf"].set_transform(
            mc.transformations.translation_matrix([-centre[0], -centre[1], 0.0])
        )
        for name, pts, color in (("desired", r.q_d, 0x888888), ("actual", r.q, 0x1F77B4)):
            finite = pts[np.all(np.isfinite(pts[:, :2]), axis=1), :2]
            if finite.size:
                xyz = np.vstack([finite.T, np.full(len(finite), 0.01)])
                self.vis[f"nhmf/path/{name}"].set_object(
                    g.Line(
                        g.PointsGeometry(xyz.astype(np.float32)),
                        g.LineBasicMaterial(color=color, linewidth=2),
                    )
                )
        self.vis["nhmf/desired_point"].set_object(
            g.Sphere(0.04), g.MeshLambertMaterial(color=0x2CA02C)
        )
        self.vis["nhmf/lambda"].set_object(
            g.Cylinder(1.0, 0.015), g.MeshLambertMaterial(color=0xFF7F0E)
        )

    def _pose(self, i: int) -> dict[str, np.ndarray]:
        """Transforms of every node at sample i."""
        import pinocchio as pin

        mc = _meshcat()
        tf = mc.transformations
        r = self.results
        q_pin, _ = self.robot.to_pinocchio(r.q[i])
        pin.forwardKinematics(self.model, self.data, q_pin)
        pin.updateGeometryPlacements(self.model, self.data, self.gmodel, self.gdata)
        out = {}
        for obj in self.gmodel.geometryObjects:
            T = self.gdata.oMg[self.gmodel.getGeometryId(obj.name)].homogeneous.copy()
            T[:3, :3] = T[:3, :3] @ np.diag(obj.meshScale)
            out[self.viz.getViewerNodeName(obj, pin.GeometryType.VISUAL)] = T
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
        """Sample indices of the keyframes at ``fps`` over the run."""
        if not fps > 0:
            raise SettingError(f"fps must be > 0, got {fps!r}")
        times = np.arange(0.0, self.results.t[-1] + 1e-9, 1.0 / fps)
        return np.array([self.results.index_at(float(t)) for t in times], dtype=int)

    def write_html(self, path: str | Path, *, fps: float = 30.0) -> Path:
        """Write one self-contained HTML file with the animation (keyframes at ``fps``)."""
        mc = _meshcat()
        idx = self.frames(fps)
        anim = mc.animation.Animation(default_framerate=fps)
        for k, i in enumerate(idx):
            with anim.at_frame(self.vis, k) as frame:
                for node, T in self._pose(int(i)).items():
                    frame[node].set_transform(T)
        self.vis.set_animation(anim, play=True, repetitions=1)
        html = self.vis.static_html()
        tag = f'<meta name="nhmf-frames" content="{len(idx)}">'
        html = html.replace("<head>", "<head>" + tag, 1) if "<head>" in html else tag + html
        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        return atomic_write(p, html)  # a unique temporary name, removed on any failure

    def play(self, *, speed: float = 1.0, fps: float = 30.0) -> None:
        """Play in real time (× ``speed``) in the open viewer; Ctrl-C stops cleanly."""
        if not speed > 0:
            raise SettingError(f"speed must be > 0, got {speed!r}")
        period = 1.0 / (fps * speed)
        try:
            for i in self.frames(fps):
                start = time.perf_counter()
                for node, T in self._pose(int(i)).items():
                    self.vis[node].set_transform(T)
                time.sleep(max(0.0, period - (time.perf_counter() - start)))
        except KeyboardInterrupt:
            pass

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


def robot_of(results: Results) -> PlanarBaseModel:
    """The model a results object was produced on (from ``meta["robot"]`` and its locks)."""
    from .model import load

    meta = results.meta
    robot = meta.get("robot")
    if not robot:
        raise SettingError("results.meta has no 'robot': pass the model explicitly")
    keep = list(meta.get("coordinates", [])[3:])
    locked = {k: v for k, v in meta.get("locked", {}).items() if v != 0.0}
    return load(robot, keep=keep, lock=locked or None)

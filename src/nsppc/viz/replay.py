"""Self-contained HTML replays of a run, viewable offline in any browser.

:func:`export_html` turns a :class:`~nsppc.sim.simlog.SimLog` into one HTML file: meshcat's viewer (three.js, inlined)
with the robot's motion over the whole run as an animation (the viewer's "Animations" panel plays, pauses and
scrubs it, at real time), the set points as spheres, the end-effector trail as a line, and an arrow at the point
of application of each :class:`~nsppc.sim.disturbances.PointForce` while it acts, its length proportional to the
force. The page title gives each force's peak magnitude and the arrows' scale.

>>> log = Simulator(robot, dt=1e-3, disturbances=[push]).run(controller, q0, v0, 10.0)   # doctest: +SKIP
>>> export_html(robot, log, "run.html", setpoints=targets, forces=[push], fps=30)      # doctest: +SKIP
>>> screenshot("run.html", "run.png")                 # headless Chromium, for a README  # doctest: +SKIP

How: the scene is sent to a meshcat server, whose static export inlines the viewer's JavaScript and every
drawing command. The server is a child process started for the export only, with both its sockets (ZeroMQ and
the viewer's HTTP file server) bound to ``127.0.0.1``: meshcat 0.3.2's own launcher binds the HTTP side to every
interface. It is stopped (killed and waited for) when the export ends, also when the export fails, and it exits
by itself if this process dies (it watches its standard input). The page's drawing commands are then made to
run while it loads (meshcat's page runs them in ``fetch`` callbacks, after the load event), so the scene is
complete as soon as the page is: what a screenshot taken at load shows.
"""

from __future__ import annotations

import contextlib
import html
import math
import os
import queue
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import meshcat
import meshcat.geometry as mg
import meshcat.transformations as mtf
import numpy as np
import pinocchio as pin
import zmq
from meshcat.animation import Animation
from meshcat.visualizer import ViewerWindow

from nsppc.atomic import atomic_open, atomic_write_bytes
from nsppc.errors import NsppcError, list_choices
from nsppc.model.robot import Robot
from nsppc.sim.disturbances import PointForce
from nsppc.sim.simlog import SimLog

__all__ = ["CHROMIUM_FLAGS", "CHROMIUM_NAMES", "ReplayError", "export_html", "find_chromium", "screenshot"]

FloatArray = np.ndarray[Any, np.dtype[np.float64]]

#: Seconds to wait for the meshcat server to start.
SERVER_START_TIMEOUT = 30.0
#: Seconds to wait for the meshcat server to answer one request (the static export of a meshed robot is large).
SERVER_REPLY_TIMEOUT = 120.0
#: The only address the meshcat server binds.
LOOPBACK = "127.0.0.1"

#: Root of everything the replay adds to the meshcat scene.
_ROOT = "nsppc"
#: Length of the longest force arrow, as a fraction of the scene's radius.
_ARROW_FRACTION = 0.35
_ARROW_HEAD = 0.25  # fraction of an arrow's length taken by its head
#: Directions the camera looks from (world frame, towards the scene's centre): planar motions, others.
_VIEW_PLANAR = (0.2, -0.5, 1.0)
_VIEW_3D = (1.0, 0.6, 0.8)
#: Spacings the floor grid chooses from [m].
_GRID_SPACINGS = (0.05, 0.1, 0.25, 0.5, 1.0, 2.0, 5.0, 10.0)
_COLOR_GRID = 0x9A9A9A
_COLOR_ARROW = 0xD62728
_COLOR_SETPOINT = 0x2CA02C
_COLOR_TRAIL = 0xE377C2
_COLOR_SKELETON = 0x4C72B0

# The server process: meshcat's own ZMQ-websocket bridge, with the HTTP file server bound to loopback (meshcat
# 0.3.2 listens on every interface there, and only uses the host for the ZeroMQ URL). It prints its URLs like
# ``python -m meshcat.servers.zmqserver`` and exits when its standard input closes (its parent stopped or died).
_SERVER_SCRIPT = r"""
import os, sys, threading

HOST, MESHCAT_PARENT = sys.argv[1], sys.argv[2]
if MESHCAT_PARENT not in sys.path:
    sys.path.append(MESHCAT_PARENT)  # the meshcat this process imported, after everything else
from meshcat.servers import zmqserver


class LoopbackBridge(zmqserver.ZMQWebSocketBridge):
    def make_app(self):
        app = super().make_app()
        listen = app.listen

        def listen_on_host(port, address=None, **kwargs):
            return listen(port, address=HOST, **kwargs)

        app.listen = listen_on_host
        return app


def exit_with_parent():
    sys.stdin.buffer.read()
    os._exit(0)


threading.Thread(target=exit_with_parent, daemon=True).start()
bridge = LoopbackBridge(host=HOST)
print("zmq_url=" + bridge.zmq_url, flush=True)
print("web_url=" + bridge.web_url, flush=True)
bridge.run()
"""


class ReplayError(NsppcError):
    """A replay cannot be made: bad arguments, or the meshcat server or the browser failed.

    Bad arguments are a log that does not fit the robot, an unknown link, a bad frame rate or set points.
    """


# ---------------------------------------------------------------------------------------------- the server


class _LoopbackServer:
    """A meshcat server in a child process, bound to the loopback address only.

    Attributes:
        proc: The server process.
        zmq_url: Its ZeroMQ URL (``tcp://127.0.0.1:<port>``).
        web_url: Its viewer's URL (``http://127.0.0.1:<port>/static/``; not needed for a static export).
    """

    def __init__(self, proc: subprocess.Popen[bytes], stderr: IO[bytes], zmq_url: str, web_url: str) -> None:
        self.proc = proc
        self.zmq_url = zmq_url
        self.web_url = web_url
        self._stderr = stderr

    @classmethod
    def start(cls, timeout: float = SERVER_START_TIMEOUT) -> _LoopbackServer:
        """Start a server and wait until it has printed its URLs.

        Args:
            timeout: Seconds to wait for the server to start [s].

        Returns:
            The running server; call :meth:`stop` when done.

        Raises:
            ReplayError: The server exited, did not start in time, or reported a non-loopback address (it is
                stopped before the error propagates).
        """
        meshcat_parent = str(Path(meshcat.__file__).resolve().parent.parent)
        stderr = tempfile.TemporaryFile()  # noqa: SIM115 - closed by stop(), which every path reaches
        try:
            proc = subprocess.Popen(
                [sys.executable, "-u", "-c", _SERVER_SCRIPT, LOOPBACK, meshcat_parent],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                stderr=stderr,
            )
        except BaseException:
            stderr.close()
            raise
        server = cls(proc, stderr, "", "")
        try:
            lines = server._read_lines(2, timeout)
            server.zmq_url = _after(lines[0], "zmq_url=")
            server.web_url = _after(lines[1], "web_url=")
            for url in (server.zmq_url, server.web_url):
                if f"//{LOOPBACK}:" not in url:
                    raise ReplayError(f"the meshcat server reported {url!r}, not an address on {LOOPBACK}")
        except BaseException:
            server.stop()
            raise
        return server

    def _read_lines(self, count: int, timeout: float) -> list[str]:
        """Read ``count`` lines of the server's output, waiting at most ``timeout`` seconds in all."""
        lines: queue.Queue[bytes] = queue.Queue()
        stdout = self.proc.stdout
        assert stdout is not None  # opened with PIPE

        def read() -> None:
            for _ in range(count):
                line = stdout.readline()
                lines.put(line)
                if not line:
                    return

        threading.Thread(target=read, name="meshcat-server-output", daemon=True).start()
        deadline = time.monotonic() + timeout
        out: list[str] = []
        while len(out) < count:
            try:
                line = lines.get(timeout=max(0.0, deadline - time.monotonic()))
            except queue.Empty:
                raise ReplayError(
                    f"the meshcat server did not start within {timeout:g} s{self._stderr_tail()}"
                ) from None
            if not line:
                self.proc.wait(timeout=5.0)
                raise ReplayError(
                    f"the meshcat server exited with code {self.proc.returncode} before it started{self._stderr_tail()}"
                )
            out.append(line.decode("utf-8", "replace").strip())
        return out

    def _stderr_tail(self) -> str:
        try:
            self._stderr.seek(0)
            text = self._stderr.read().decode("utf-8", "replace").strip()
        except (OSError, ValueError):
            return ""
        return f"; its error output ends with:\n{text[-2000:]}" if text else ""

    @property
    def running(self) -> bool:
        """Whether the server process is still alive."""
        return self.proc.poll() is None

    def stop(self) -> None:
        """Kill the server process and wait for it; safe to call more than once."""
        try:
            if self.proc.poll() is None:
                self.proc.kill()
            self.proc.wait(timeout=30.0)
        finally:
            for pipe in (self.proc.stdin, self.proc.stdout):
                if pipe is not None:
                    with contextlib.suppress(OSError):  # a broken pipe to a dead process
                        pipe.close()
            self._stderr.close()


def _after(line: str, prefix: str) -> str:
    if not line.startswith(prefix):
        raise ReplayError(f"unexpected output from the meshcat server: {line!r} (expected {prefix}...)")
    return line[len(prefix) :]


class _Window(ViewerWindow):  # type: ignore[misc]  # meshcat is untyped
    """meshcat's client window on an already running server, with timeouts and no console output."""

    def __init__(self, zmq_url: str, web_url: str, timeout: float) -> None:
        # ViewerWindow.__init__ would print the URL and ask the server for it; set its attributes directly.
        self.server_proc = None
        self.zmq_url = zmq_url
        self.web_url = web_url
        self.zmq_socket = self.context.socket(zmq.REQ)
        milliseconds = round(timeout * 1000)
        self.zmq_socket.setsockopt(zmq.RCVTIMEO, milliseconds)
        self.zmq_socket.setsockopt(zmq.SNDTIMEO, milliseconds)
        self.zmq_socket.setsockopt(zmq.LINGER, 0)
        self.zmq_socket.connect(zmq_url)
        self._timeout = timeout

    def send(self, command: Any) -> None:
        """Send one drawing command and wait for the server's acknowledgement."""
        try:
            super().send(command)
        except zmq.Again:
            raise ReplayError(f"the meshcat server did not answer within {self._timeout:g} s") from None

    def get_scene(self) -> str:
        """The static HTML of the scene."""
        try:
            return str(super().get_scene())
        except zmq.Again:
            raise ReplayError(f"the meshcat server did not export the scene within {self._timeout:g} s") from None

    def close(self) -> None:
        """Close the socket (the server is stopped by its owner)."""
        self.zmq_socket.close(linger=0)


# ---------------------------------------------------------------------------------------------- the scene


@dataclass(frozen=True)
class _Frames:
    """The log rows shown, one per animation frame."""

    rows: np.ndarray[Any, np.dtype[np.intp]]  # index into the log, per frame
    times: FloatArray  # log time of each frame [s]
    fps: float


def _frames(log: SimLog, fps: float) -> _Frames:
    """One frame every ``1 / fps`` seconds from the log's first row to its last, each the nearest logged row."""
    t = np.asarray(log.t, dtype=float)
    count = math.floor((float(t[-1]) - float(t[0])) * fps + 1e-9) + 1
    wanted = float(t[0]) + np.arange(count) / fps
    right = np.clip(np.searchsorted(t, wanted), 0, len(t) - 1)
    left = np.clip(right - 1, 0, len(t) - 1)
    rows = np.where(np.abs(t[left] - wanted) <= np.abs(t[right] - wanted), left, right).astype(np.intp)
    return _Frames(rows=rows, times=t[rows], fps=fps)


def _setpoint_positions(setpoints: np.ndarray[Any, Any] | None, z: float) -> FloatArray:
    if setpoints is None:
        return np.zeros((0, 3))
    points = np.array(setpoints, dtype=float)
    if points.ndim == 1:
        points = points[None, :]
    if points.ndim != 2 or points.shape[1] < 2 or points.size == 0:
        raise ReplayError(
            "setpoints must be an array of task positions, shape (n, 2) (planar, drawn at the end effector's "
            f"height) or (n, 3+) (the first 3 columns are the position) [m], got shape {np.shape(setpoints)}"
        )
    if not np.all(np.isfinite(points)):
        raise ReplayError("setpoints must be finite")
    if points.shape[1] == 2:
        return np.column_stack([points, np.full(len(points), z)])
    return np.array(points[:, :3])


def _arrow_pose(point: FloatArray, force: FloatArray, length: float) -> tuple[FloatArray, list[float]]:
    """Pose (4x4, unscaled) and scale of an arrow whose local +y is the force and whose tip is at ``point``."""
    direction = force / np.linalg.norm(force)
    rotation = pin.Quaternion.FromTwoVectors(np.array([0.0, 1.0, 0.0]), direction).toRotationMatrix()
    pose = np.eye(4)
    pose[:3, :3] = rotation
    pose[:3, 3] = point
    return pose, [1.0, length, 1.0]


def _camera_position(radius: float, direction: Sequence[float]) -> list[float]:
    """The camera's position in meshcat's rotated (y-up) camera frame, looking at the origin from ``direction``."""
    unit = np.asarray(direction, dtype=float)
    unit = unit / np.linalg.norm(unit)
    half_fov = math.radians(75.0) / 2.0  # meshcat's default camera
    offset = 1.25 * radius / math.sin(half_fov) * unit
    return [float(offset[0]), float(offset[2]), float(-offset[1])]


class _SceneBuilder:
    """Sends one replay's scene to a meshcat visualizer and records its animation."""

    def __init__(self, vis: Any, robot: Robot, log: SimLog, frames: _Frames) -> None:
        self.vis = vis
        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()  # never the robot's own data
        self.log = log
        self.frames = frames
        self.animation = Animation(default_framerate=frames.fps)
        q = np.asarray(log.q, dtype=float)[frames.rows]
        self.q = q
        self.ee = np.empty((len(q), 3))
        joints = np.empty((len(q), max(self.model.njoints - 1, 0), 3))
        for k, qk in enumerate(q):
            pin.framesForwardKinematics(self.model, self.data, qk)
            self.ee[k] = self.data.oMf[robot.frame_id].translation
            for j in range(1, self.model.njoints):
                joints[k, j - 1] = self.data.oMi[j].translation
        self.joints = joints

    # -------------------------------------------------------------- the robot

    def robot_model(self) -> None:
        """The robot's visual geometry (or a skeleton of spheres if it has none), posed and animated."""
        visual = self.robot.visual_model
        if visual is None or visual.ngeoms == 0:
            self._skeleton()
            return
        from pinocchio.visualize import MeshcatVisualizer

        viz = MeshcatVisualizer(self.model, None, visual)
        viz.initViewer(viewer=self.vis)
        viz.loadViewerModel(rootNodeName=f"{_ROOT}/robot")
        viz.display(self.q[0])  # the static pose (and the meshes' scale, which the animation keeps)
        geometry_data = visual.createData()
        moving = [(i, obj) for i, obj in enumerate(visual.geometryObjects) if obj.parentJoint > 0]
        for k, qk in enumerate(self.q):
            pin.forwardKinematics(self.model, self.data, qk)
            pin.updateGeometryPlacements(self.model, self.data, visual, geometry_data)
            with self.animation.at_frame(self.vis, k) as frame:
                for i, obj in moving:
                    name = viz.getViewerNodeName(obj, pin.GeometryType.VISUAL)
                    frame[name].set_transform(geometry_data.oMg[i].homogeneous)

    def _skeleton(self) -> None:
        radius = 0.03 * self.radius()
        material = mg.MeshLambertMaterial(color=_COLOR_SKELETON)
        names = [f"{_ROOT}/skeleton/joint{j}" for j in range(self.joints.shape[1])] + [f"{_ROOT}/skeleton/ee"]
        for name in names:
            self.vis[name].set_object(mg.Sphere(radius), material)
        for k in range(len(self.q)):
            with self.animation.at_frame(self.vis, k) as frame:
                for j, name in enumerate(names):
                    position = self.joints[k, j] if j < self.joints.shape[1] else self.ee[k]
                    frame[name].set_transform(mtf.translation_matrix(position))
        for j, name in enumerate(names):
            position = self.joints[0, j] if j < self.joints.shape[1] else self.ee[0]
            self.vis[name].set_transform(mtf.translation_matrix(position))

    # -------------------------------------------------------------- overlays

    def points(self) -> FloatArray:
        """Every point the scene shows (end effector, joints), for the camera and the sizes."""
        return np.concatenate([self.ee, self.joints.reshape(-1, 3), np.zeros((1, 3))])

    def radius(self) -> float:
        """Half the diagonal of the box holding the robot's motion, at least 0.3 m."""
        points = self.points()
        return max(0.3, 0.5 * float(np.linalg.norm(points.max(axis=0) - points.min(axis=0))))

    def trail(self) -> None:
        """The end-effector path over the whole run, as a line."""
        if len(self.ee) < 2:
            return
        geometry = mg.PointsGeometry(np.asarray(self.ee.T, dtype=np.float32))
        self.vis[f"{_ROOT}/trail"].set_object(mg.Line(geometry, mg.LineBasicMaterial(color=_COLOR_TRAIL)))

    def setpoints(self, positions: FloatArray) -> None:
        """A small sphere at each set point."""
        radius = 0.025 * self.radius()
        material = mg.MeshLambertMaterial(color=_COLOR_SETPOINT, opacity=0.8, transparent=True)
        for i, position in enumerate(positions):
            node = self.vis[f"{_ROOT}/setpoints/{i}"]
            node.set_object(mg.Sphere(radius), material)
            node.set_transform(mtf.translation_matrix(position))

    def forces(self, forces: Sequence[PointForce]) -> list[str]:
        """An arrow per force, shown while it acts; returns one caption per force for the title."""
        if not forces:
            return []
        peak = max(float(np.linalg.norm(np.asarray(f.force, dtype=float))) for f in forces)
        if peak == 0.0:
            return [f"force {i + 1} on {f.link}: 0 N" for i, f in enumerate(forces)]
        scale = _ARROW_FRACTION * self.radius() / peak  # [m/N]
        shaft_radius = 0.012 * self.radius()
        material = mg.MeshLambertMaterial(color=_COLOR_ARROW)
        captions = []
        for i, force in enumerate(forces):
            frame_id = self.model.getFrameId(force.link, pin.FrameType.BODY)
            point = np.asarray(force.point, dtype=float)
            full = np.asarray(force.force, dtype=float)
            magnitude = float(np.linalg.norm(full))
            scales = np.array([force.window.scale(float(t)) for t in self.frames.times])
            active = (scales > 0.0) & (magnitude > 0.0)
            largest = magnitude * float(scales.max(initial=0.0))
            captions.append(f"force {i + 1} on {force.link}: {largest:.3g} N peak")
            if not active.any():
                continue
            path = f"{_ROOT}/forces/{i}"
            shaft = 1.0 - _ARROW_HEAD  # the arrow spans local y in [-1, 0] (tip at the point), scaled by its length
            shaft_node = self.vis[f"{path}/shaft"]
            shaft_node.set_object(mg.Cylinder(shaft, shaft_radius), material)
            shaft_node.set_transform(mtf.translation_matrix([0.0, -1.0 + shaft / 2.0, 0.0]))
            head_node = self.vis[f"{path}/head"]
            head_node.set_object(mg.Cylinder(_ARROW_HEAD, radiusTop=0.0, radiusBottom=2.5 * shaft_radius), material)
            head_node.set_transform(mtf.translation_matrix([0.0, -_ARROW_HEAD / 2.0, 0.0]))
            self.vis[path].set_property("visible", bool(active[0]))
            last = len(active) - 1
            for k, on in enumerate(active):
                flips = k == 0 or k == last or on != active[k - 1]
                if not (on or flips):
                    continue
                with self.animation.at_frame(self.vis, k) as frame:
                    node = frame[path]
                    if flips:
                        node.set_property("visible", "boolean", bool(on))
                    if on:
                        pin.framesForwardKinematics(self.model, self.data, self.q[k])
                        world_point = np.asarray(self.data.oMf[frame_id].act(point))
                        pose, stretch = _arrow_pose(world_point, scales[k] * full, scales[k] * magnitude * scale)
                        node.set_transform(pose)
                        node.set_property("scale", "vector3", stretch)
        captions.append(f"arrows {scale:.3g} m/N")
        return captions

    def stage(self, extra: FloatArray) -> None:
        """Frame the whole motion with the camera, over a floor grid sized to it.

        The camera looks from above at a planar motion, from the front and side at others. meshcat 0.3.2's
        camera always looks at the world origin (its orbit target cannot be set), so the scene (everything under
        ``/meshcat`` and the axes) is moved to put the motion's centre there. meshcat's 20 m grid is replaced by
        one a few times the motion's size, which stays in front of the camera (software renderers such as
        headless Chromium's drop lines that cross the camera plane).

        Args:
            extra: More points to keep in view (the set points), ``(n, 3)`` [m].
        """
        points = np.concatenate([self.points(), extra.reshape(-1, 3)])
        low, high = points.min(axis=0), points.max(axis=0)
        center = 0.5 * (low + high)
        extent = high - low
        radius = max(0.3, 0.5 * float(np.linalg.norm(extent)))
        planar = extent[2] < 0.05 * max(float(extent[0]), float(extent[1]), 1e-9)
        floor = float(low[2]) - 0.05 * radius if planar else min(0.0, float(low[2]))
        self._grid(center, radius, floor)
        shift = mtf.translation_matrix(-center)
        for node in ("/meshcat", "/Axes"):
            self.vis[node].set_transform(shift)
        position = _camera_position(radius, _VIEW_PLANAR if planar else _VIEW_3D)
        self.vis["/Cameras/default/rotated/<object>"].set_property("position", position)

    def _grid(self, center: FloatArray, radius: float, z: float) -> None:
        spacing = max([s for s in _GRID_SPACINGS if s <= radius / 4.0], default=_GRID_SPACINGS[0])
        count = math.ceil(1.6 * radius / spacing)
        x0, y0 = (round(float(c) / spacing) * spacing for c in center[:2])
        half = count * spacing
        ticks = np.arange(-count, count + 1) * spacing
        segments = []
        for tick in ticks:
            segments += [(x0 + tick, y0 - half, z), (x0 + tick, y0 + half, z)]
            segments += [(x0 - half, y0 + tick, z), (x0 + half, y0 + tick, z)]
        geometry = mg.PointsGeometry(np.asarray(segments, dtype=np.float32).T)
        material = mg.LineBasicMaterial(color=_COLOR_GRID)
        self.vis["/Grid"].set_property("visible", False)
        self.vis[f"{_ROOT}/grid"].set_object(mg.LineSegments(geometry, material))

    def play(self) -> None:
        """Send the animation (it plays once on load, then holds the last pose)."""
        if self.animation.clips:
            self.vis.set_animation(self.animation, play=True, repetitions=1)


# ---------------------------------------------------------------------------------------------- export


def _check(robot: Robot, log: SimLog, forces: Sequence[PointForce], fps: float) -> float:
    if len(log) == 0:
        raise ReplayError("the log is empty: nothing to replay")
    if log.q.shape[1] != robot.nq:
        raise ReplayError(
            f"the log's q has {log.q.shape[1]} columns but {robot.name} has nq={robot.nq}: "
            f"is it a log of another robot ({log.meta.get('robot', '?')})?"
        )
    if not np.all(np.isfinite(log.q)):
        raise ReplayError("the log's q is not finite everywhere (a diverged run?): cut it before the divergence")
    try:
        rate = float(fps)
    except (TypeError, ValueError):
        raise ReplayError(f"fps must be a positive number of frames per second, got {fps!r}") from None
    if not (math.isfinite(rate) and rate > 0):
        raise ReplayError(f"fps must be a positive, finite number of frames per second, got {rate}")
    links = robot.link_names
    for i, force in enumerate(forces):
        if not isinstance(force, PointForce):
            raise ReplayError(f"forces[{i}] must be a PointForce, got {type(force).__name__}")
        if force.link not in links:
            raise ReplayError(f"forces[{i}]: unknown link {force.link!r} in {robot.name}; links: {list_choices(links)}")
    return rate


def _default_title(robot: Robot, log: SimLog) -> str:
    controller = log.meta.get("controller")
    duration = float(log.t[-1] - log.t[0]) + float(log.meta.get("dt", 0.0))
    parts = [f"{robot.name} replay"]
    if controller:
        parts.append(str(controller))
    parts.append(f"{duration:.4g} s")
    return " - ".join(parts)


_VIEWER_LINE = 'var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));'
_FETCH_COMMAND = re.compile(
    r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]*)"\)\s*'
    r"\.then\(res => res\.arrayBuffer\(\)\)\s*"
    r"\.then\(buffer => viewer\.handle_command_bytearray\(new Uint8Array\(buffer\)\)\);"
)
_RUN_COMMAND = """
function nsppcRun(text) {
    try {
        const raw = atob(text);
        const bytes = new Uint8Array(raw.length);
        for (let i = 0; i < raw.length; i++) bytes[i] = raw.charCodeAt(i);
        viewer.handle_command_bytearray(bytes);
    } catch (error) {
        console.error("replay: a drawing command failed", error);
    }
}
"""


def _synchronous_commands(page: str) -> str:
    """Run the page's drawing commands in order while it loads, instead of in ``fetch`` callbacks.

    meshcat's static page decodes each command from a ``data:`` URL with ``fetch``, which resolves after the
    page has loaded (seconds later for large meshes): a screenshot or a slow machine would show an empty scene
    first. Decoding them inline draws the whole scene before the load event, in order. A page whose commands do
    not have the expected form is returned unchanged.
    """
    if _VIEWER_LINE not in page:
        return page
    converted, count = _FETCH_COMMAND.subn(lambda match: f'nsppcRun("{match.group(1)}");', page)
    if count == 0:
        return page
    return converted.replace(_VIEWER_LINE, _VIEWER_LINE + _RUN_COMMAND, 1)


def _with_title(page: str, title: str) -> str:
    tag = f"<title>{html.escape(title)}</title>"
    if "<title>MeshCat</title>" in page:
        return page.replace("<title>MeshCat</title>", tag, 1)
    return page.replace("<head>", "<head>" + tag, 1)


def _static_scene(build: Callable[[Any], None]) -> str:
    """The static HTML of the meshcat scene drawn by ``build(visualizer)``, through a loopback server.

    The server is started for this call only and stopped before it returns or raises.
    """
    server = _LoopbackServer.start()
    window: _Window | None = None
    try:
        window = _Window(server.zmq_url, server.web_url, SERVER_REPLY_TIMEOUT)
        vis = meshcat.Visualizer(window=window)
        build(vis)
        return str(vis.static_html())
    finally:
        try:
            if window is not None:
                window.close()
        finally:
            server.stop()


def _replay_page(
    robot: Robot,
    log: SimLog,
    setpoints: np.ndarray[Any, Any] | None,
    forces: Sequence[PointForce],
    fps: float,
    title: str | None,
    draw_robot: bool = True,
) -> str:
    """The replay's HTML (see :func:`export_html`); ``draw_robot=False`` leaves the robot out (for tests)."""
    rate = _check(robot, log, forces, fps)
    frames = _frames(log, rate)
    builder = _SceneBuilder(None, robot, log, frames)
    marks = _setpoint_positions(setpoints, float(builder.ee[0, 2]))
    captions: list[str] = []

    def build(vis: Any) -> None:
        builder.vis = vis
        if draw_robot:
            builder.robot_model()
        builder.trail()
        builder.setpoints(marks)
        captions.extend(builder.forces(forces))
        builder.stage(marks)
        builder.play()

    page = _synchronous_commands(_static_scene(build))
    page = _with_title(page, "; ".join([title if title is not None else _default_title(robot, log), *captions]))
    return page


def export_html(
    robot: Robot,
    log: SimLog,
    path: str | os.PathLike[str],
    *,
    setpoints: np.ndarray[Any, Any] | None = None,
    forces: Sequence[PointForce] = (),
    fps: float = 30.0,
    title: str | None = None,
) -> Path:
    """Write one self-contained HTML file that replays a run in a browser, offline.

    The page holds meshcat's viewer and the whole scene: the robot (its visual geometry: URDF primitives or
    meshes; spheres at the joints if it has none) moving as logged, at real time, through meshcat's animation
    player (open the controls, "Animations": play, pause, scrub); the set points as green spheres; the
    end-effector trail as a line; and for each point force a red arrow whose tip is the point of application,
    shown while the force acts, its length proportional to the force at that time. The page title names the
    run, each force's peak magnitude and the arrows' scale [m/N]. It loads no file and no URL.

    Args:
        robot: The robot of the run (its model must match the log's ``q``).
        log: The run's log.
        path: The HTML file to write (atomically); its folder must exist.
        setpoints: Set points to mark, shape ``(n, 2)`` (planar tasks: drawn at the end effector's height) or
            ``(n, 3+)`` (the first three columns are a position) [m]; a single point may be given as a vector.
        forces: The point forces to draw, usually the run's :class:`~nsppc.sim.disturbances.PointForce`
            disturbances (an arrow for the force; a pure torque is not drawn).
        fps: Frames per second of the animation: the log is decimated to this rate (the nearest logged row
            per frame), which sets the file's size for long runs.
        title: The page title; default ``"<robot> replay - <controller> - <duration> s"``. The forces'
            magnitudes are appended to it.

    Returns:
        The path written.

    Raises:
        ReplayError: The log is empty, does not fit the robot or is not finite, ``fps`` is not positive, a set
            point array has a bad shape, a force names an unknown link, or the meshcat server failed (it is
            stopped in every case).
        OSError: The file cannot be written.
    """
    page = _replay_page(robot, log, setpoints, forces, fps, title)
    target = Path(path)
    with atomic_open(target, "w") as file:
        file.write(page)
    return target


# ---------------------------------------------------------------------------------------------- screenshots

#: Chromium executables looked for, in order, when none is given.
CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
#: Flags for a headless screenshot: software WebGL, no network services, no first-run or profile state.
CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--hide-scrollbars",
)


def find_chromium() -> str | None:
    """The path of a Chromium (or Chrome) executable on ``PATH``, or ``None``."""
    for name in CHROMIUM_NAMES:
        found = shutil.which(name)
        if found:
            return found
    return None


def screenshot(
    html_path: str | os.PathLike[str],
    png_path: str | os.PathLike[str],
    *,
    size: tuple[int, int] = (1200, 900),
    chromium: str | None = None,
    timeout: float = 60.0,
    virtual_time_budget: int | None = None,
) -> Path:
    """Render an HTML file (a replay) to a PNG with headless Chromium.

    Args:
        html_path: The page.
        png_path: The PNG to write (atomically); its folder must exist.
        size: Window width and height [px].
        chromium: The browser executable; default: the first of :data:`CHROMIUM_NAMES` on ``PATH``.
        timeout: Seconds before the browser (its whole process group) is killed and the call fails [s].
        virtual_time_budget: If given, Chromium's ``--virtual-time-budget`` [ms] (the page's clock runs this far
            before the capture); by default the capture follows the page load.

    Returns:
        The PNG's path.

    Raises:
        ReplayError: No Chromium was found (install it with ``scripts/install_chromium.sh``), it failed, timed
            out, or wrote no image.
    """
    browser = chromium or find_chromium()
    if browser is None:
        raise ReplayError(
            f"no Chromium found on PATH (looked for {', '.join(CHROMIUM_NAMES)}); "
            "install it with scripts/install_chromium.sh"
        )
    page = Path(html_path).resolve()
    if not page.is_file():
        raise ReplayError(f"no such page: {page}")
    target = Path(png_path)
    with tempfile.TemporaryDirectory(prefix="nsppc-chromium-") as scratch:
        shot = Path(scratch) / "shot.png"
        args = [
            browser,
            *CHROMIUM_FLAGS,
            f"--user-data-dir={Path(scratch) / 'profile'}",
            f"--screenshot={shot}",
            f"--window-size={int(size[0])},{int(size[1])}",
        ]
        if virtual_time_budget is not None:
            args.append(f"--virtual-time-budget={int(virtual_time_budget)}")
        args.append(page.as_uri())
        proc = subprocess.Popen(
            args, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True
        )
        try:
            output, _ = proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            _kill_group(proc)
            raise ReplayError(f"{browser} did not render {page} within {timeout:g} s") from None
        finally:
            _kill_group(proc)  # the browser's helper processes, if any outlived it
        if proc.returncode != 0 or not shot.is_file():
            text = output.decode("utf-8", "replace").strip()[-2000:]
            raise ReplayError(f"{browser} failed to render {page} (exit code {proc.returncode}):\n{text}")
        data = shot.read_bytes()
    atomic_write_bytes(target, data)
    return target


def _kill_group(proc: subprocess.Popen[bytes]) -> None:
    """Kill the process group a browser was started in (its own session), then reap the browser."""
    killpg = getattr(os, "killpg", None)
    if killpg is None:  # pragma: no cover - not POSIX: no process groups, kill the browser only
        with contextlib.suppress(OSError):
            proc.kill()
    else:
        with contextlib.suppress(ProcessLookupError, PermissionError):
            killpg(proc.pid, signal.SIGKILL)
    with contextlib.suppress(subprocess.TimeoutExpired):
        proc.wait(timeout=10.0)

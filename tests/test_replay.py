"""HTML replays: one self-contained file, the animation, the arrows, the loopback server, and real renders."""

from __future__ import annotations

import base64
import ipaddress
import math
import os
import re
import shutil
import subprocess
import sys
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import pytest
import umsgpack
from PIL import Image

from nsppc.control.protocol import Command
from nsppc.model.robot import Robot
from nsppc.sim.disturbances import PointForce, Window
from nsppc.sim.simlog import SimLog
from nsppc.sim.simulator import Simulator
from nsppc.viz import meshcat_client, replay, scene
from nsppc.viz import screenshot as screenshot_module
from nsppc.viz.replay import ReplayError, export_html, screenshot

ROOT = Path(__file__).resolve().parents[1]
PANDA_READY = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
WINDOW = (1200, 900)
#: A drawn robot changes at least this fraction of the pixels (measured: ~2 % planar, ~12 % Panda).
MIN_ROBOT_PIXELS = 0.003
PUSH = PointForce("link2", point=[0.65, 0.0, 0.0], force=[0.0, 60.0, 0.0], window=Window(0.3, 1.0))


class GravityCompensation:
    """``tau = g(q)``: the arm floats, and moves only when pushed."""

    name = "gravity-compensation"

    def __init__(self, robot: Robot) -> None:
        self.robot = robot

    def reset(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        pass

    def compute(self, t: float, q: np.ndarray, v: np.ndarray) -> Command:
        return Command(self.robot.terms(q, v).g)


def run(robot: Robot, q0: np.ndarray, duration: float, forces: list[PointForce], dt: float = 2e-3) -> SimLog:
    simulator = Simulator(robot, dt=dt, disturbances=forces)
    return simulator.run(GravityCompensation(robot), q0, np.zeros(robot.nv), duration)


# ------------------------------------------------------------------------------------------ helpers


def commands(page: str) -> list[dict[str, Any]]:
    """The meshcat drawing commands a replay page runs, decoded."""
    found = re.findall(r'nsppcRun\("([A-Za-z0-9+/=]*)"\)', page)
    assert found, "the page runs no drawing command"
    return [umsgpack.unpackb(base64.b64decode(text)) for text in found]


def clips(page: str) -> dict[str, dict[str, Any]]:
    """The animation clips by object path."""
    animations = [c for c in commands(page) if c["type"] == "set_animation"]
    assert len(animations) == 1
    return {entry["path"]: entry["clip"] for entry in animations[0]["animations"]}


def track(clip: dict[str, Any], name: str) -> list[dict[str, Any]]:
    return next(t["keys"] for t in clip["tracks"] if t["name"] == name)


def external_urls(page: str) -> list[str]:
    """http(s) URLs in the page other than XML namespace names (which three.js compares, never fetches)."""
    urls = re.findall(r"https?://[^\s\"'<>()]+", page)
    return [url for url in urls if not url.startswith("http://www.w3.org/")]


def listening() -> dict[int, tuple[str, int]]:
    """Listening TCP sockets of this machine: inode -> (address, port), from /proc/net/tcp and tcp6."""
    found: dict[int, tuple[str, int]] = {}
    for table, size in (("/proc/net/tcp", 4), ("/proc/net/tcp6", 16)):
        if not os.path.exists(table):
            continue
        for line in Path(table).read_text().splitlines()[1:]:
            fields = line.split()
            if fields[3] != "0A":  # TCP_LISTEN
                continue
            address, port = fields[1].split(":")
            raw = bytes.fromhex(address)
            # The kernel prints each 32-bit word in host (little-endian) order.
            words = b"".join(raw[i : i + 4][::-1] for i in range(0, size, 4))
            ip = ipaddress.IPv4Address(words) if size == 4 else ipaddress.IPv6Address(words)
            found[int(fields[9])] = (str(ip), int(port, 16))
    return found


def socket_inodes(pid: int) -> set[int]:
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        match = re.fullmatch(r"socket:\[(\d+)\]", target)
        if match:
            inodes.add(int(match.group(1)))
    return inodes


def listens_of(pid: int) -> list[tuple[str, int]]:
    sockets = listening()
    return sorted(sockets[inode] for inode in socket_inodes(pid) if inode in sockets)


def children_of(pid: int) -> set[int]:
    found = set()
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            text = stat.read_text()
        except OSError:
            continue
        fields = text[text.rindex(")") + 2 :].split()
        if int(fields[1]) == pid and fields[0] != "Z":
            found.add(int(stat.parent.name))
    return found


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return state[state.rindex(")") + 2] != "Z"


def chromium() -> str:
    found = replay.find_chromium()
    if found is None:
        pytest.fail(
            "Chromium is needed to render the replays (the Debian package 'chromium', /usr/bin/chromium): "
            "install it with scripts/install_chromium.sh"
        )
    return found


def pixels(path: Path) -> np.ndarray:
    return np.asarray(Image.open(path).convert("RGB"), dtype=np.int16)


def changed(a: Path, b: Path) -> float:
    """Fraction of the pixels that differ between two screenshots of the same size."""
    first, second = pixels(a), pixels(b)
    assert first.shape == second.shape == (WINDOW[1], WINDOW[0], 3)
    return float(np.mean(np.any(first != second, axis=2)))


@pytest.fixture
def servers(monkeypatch: pytest.MonkeyPatch) -> Iterator[list[Any]]:
    """Every meshcat server an export starts, with the sockets it listened on while it ran."""
    started: list[Any] = []
    original = meshcat_client.LoopbackServer.start

    def start(*args: Any, **kwargs: Any) -> Any:
        server = original(*args, **kwargs)
        server.listens = listens_of(server.proc.pid)
        started.append(server)
        return server

    monkeypatch.setattr(meshcat_client.LoopbackServer, "start", start)
    yield started


# ------------------------------------------------------------------------------------------ fixtures


@pytest.fixture(scope="module")
def planar_log(planar: Robot) -> SimLog:
    return run(planar, np.array([0.3, 0.6, -0.4]), 1.5, [PUSH])


@pytest.fixture(scope="module")
def panda_force() -> PointForce:
    return PointForce("panda_link4", point=[0.0, 0.0, 0.0], force=[0.0, 15.0, 0.0], window=Window(0.2, 0.6))


@pytest.fixture(scope="module")
def panda_log(panda: Robot, panda_force: PointForce) -> SimLog:
    return run(panda, PANDA_READY, 1.0, [panda_force], dt=5e-3)


@pytest.fixture(scope="module")
def planar_html(planar: Robot, planar_log: SimLog, tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("planar")
    targets = np.array([[2.5, 1.5], [2.0, 2.0]])
    return export_html(planar, planar_log, folder / "replay.html", setpoints=targets, forces=[PUSH])


# ------------------------------------------------------------------------------------------ the file


def test_export_writes_one_self_contained_page(planar_html: Path) -> None:
    assert sorted(p.name for p in planar_html.parent.iterdir()) == ["replay.html"]  # no side files
    page = planar_html.read_text(encoding="utf-8")
    print(f"planar 1.5 s replay: {planar_html.stat().st_size / 1e6:.2f} MB")
    assert page.lstrip().lower().startswith("<!doctype html>")
    assert external_urls(page) == []
    assert not re.search(r"<(script|link|img|iframe)[^>]*\s(src|href)\s*=", page, re.IGNORECASE)
    assert "fetch(" not in page.split("<script>", 2)[2]  # the drawing commands run inline, load nothing
    assert "MeshCat.Viewer" in page


def test_title_names_the_run_and_the_force(planar_html: Path) -> None:
    title = re.search(r"<title>(.*?)</title>", planar_html.read_text(encoding="utf-8"))
    assert title is not None
    assert title.group(1).startswith("planar3 replay - gravity-compensation - 1.5 s")
    assert "force 0 on link2: 60 N peak" in title.group(1)
    assert re.search(r"arrows [0-9.e-]+ m/N", title.group(1))


def test_custom_title_is_escaped(planar: Robot, planar_log: SimLog, tmp_path: Path) -> None:
    path = export_html(planar, planar_log, tmp_path / "r.html", title="a <b> & c")
    assert "<title>a &lt;b&gt; &amp; c</title>" in path.read_text(encoding="utf-8")


def test_animation_is_the_log_decimated_to_fps(planar: Robot, planar_log: SimLog, tmp_path: Path) -> None:
    sizes = {}
    for fps in (30.0, 10.0):
        path = export_html(planar, planar_log, tmp_path / f"r{fps:g}.html", fps=fps)
        sizes[fps] = path.stat().st_size
        page = path.read_text(encoding="utf-8")
        expected = math.floor((planar_log.t[-1] - planar_log.t[0]) * fps + 1e-9) + 1
        animated = clips(page)
        link3 = animated["/meshcat/nsppc/robot/visuals/link3_0"]
        assert link3["fps"] == fps
        positions = track(link3, ".position")
        assert [key["time"] for key in positions] == list(range(expected))
        # Frame k shows the logged pose at t = k / fps.
        geometry = planar.visual_model.getGeometryId("link3_0")
        data, geometry_data = planar.model.createData(), planar.visual_model.createData()
        for k in (0, expected // 2, expected - 1):
            row = int(np.argmin(np.abs(planar_log.t - k / fps)))
            pin.forwardKinematics(planar.model, data, planar_log.q[row])
            pin.updateGeometryPlacements(planar.model, data, planar.visual_model, geometry_data)
            np.testing.assert_allclose(positions[k]["value"], geometry_data.oMg[geometry].translation, atol=1e-9)
        assert "/meshcat/nsppc/robot/visuals/base_0" not in animated  # fixed to the world: not animated
    assert sizes[10.0] < sizes[30.0]


def test_force_arrow_shows_while_the_force_acts(planar_html: Path, planar_log: SimLog) -> None:
    page = planar_html.read_text(encoding="utf-8")
    clip = clips(page)["/meshcat/nsppc/forces/0"]
    fps = clip["fps"]
    visible = track(clip, ".visible")
    flips = [(key["time"], key["value"]) for key in visible]
    first_on = math.ceil(PUSH.window.start * fps - 1e-9)
    first_off = math.ceil(PUSH.window.stop * fps - 1e-9)
    assert (first_on, True) in flips and (first_off, False) in flips
    assert flips[0] == (0, False)
    # Shown with a length proportional to the force, its tip at the point of application.
    title = re.search(r"arrows ([0-9.e-]+) m/N", page)
    assert title is not None
    scales = track(clip, ".scale")
    assert all(key["value"][1] == pytest.approx(60.0 * float(title.group(1)), rel=1e-2) for key in scales)
    assert {key["time"] for key in scales} == set(range(first_on, first_off))
    orientation = track(clip, ".quaternion")[0]["value"]  # +y of the arrow along +y of the world: the force
    np.testing.assert_allclose(np.abs(orientation), [0.0, 0.0, 0.0, 1.0], atol=1e-9)


def test_setpoints_trail_and_camera_are_drawn(planar_html: Path, planar_log: SimLog) -> None:
    drawn = {c["path"]: c for c in commands(planar_html.read_text(encoding="utf-8"))}
    assert {"/meshcat/nsppc/setpoints/0", "/meshcat/nsppc/setpoints/1", "/meshcat/nsppc/trail"} <= set(drawn)
    np.testing.assert_allclose(drawn["/meshcat/nsppc/setpoints/1"]["matrix"][12:15], [2.0, 2.0, 0.0], atol=1e-6)
    trail = drawn["/meshcat/nsppc/trail"]["object"]
    assert trail["object"]["type"] == "Line"
    assert "/Cameras/default/rotated/<object>" in drawn


def test_long_run_stays_small(planar: Robot, tmp_path: Path) -> None:
    log = run(planar, np.array([0.3, 0.6, -0.4]), 30.0, [PUSH], dt=1e-2)
    path = export_html(planar, log, tmp_path / "long.html", forces=[PUSH], fps=30)
    size = path.stat().st_size
    print(f"planar 30 s replay at 30 fps: {size / 1e6:.2f} MB")
    assert size < 3e6


def test_panda_replay(panda: Robot, panda_log: SimLog, panda_force: PointForce, tmp_path: Path) -> None:
    path = export_html(panda, panda_log, tmp_path / "panda.html", forces=[panda_force])
    page = path.read_text(encoding="utf-8")
    print(f"Panda 1 s replay: {path.stat().st_size / 1e6:.1f} MB")
    assert external_urls(page) == []
    meshes = [c for c in commands(page) if c["type"] == "set_object" and "/visuals/" in c["path"]]
    assert len(meshes) == panda.visual_model.ngeoms
    assert "force 0 on panda_link4: 15 N peak" in page


def test_robot_without_visual_geometry_gets_a_skeleton(planar: Robot, planar_log: SimLog, tmp_path: Path) -> None:
    bare = planar.copy()
    bare.visual_model = None
    page = export_html(bare, planar_log, tmp_path / "r.html").read_text(encoding="utf-8")
    assert "/meshcat/nsppc/skeleton/ee" in clips(page)


# ------------------------------------------------------------------------------------------ bad input


def _log_with(q: np.ndarray, log: SimLog) -> SimLog:
    rows = len(q)
    return SimLog(
        t=np.arange(rows) * 0.01,
        q=q,
        v=np.zeros((rows, log.v.shape[1])),
        tau=np.zeros((rows, log.v.shape[1])),
        tau_cmd=np.zeros((rows, log.v.shape[1])),
        tau_d=np.zeros((rows, log.v.shape[1])),
        x=np.zeros((rows, log.x.shape[1])),
        saturated=np.zeros(rows, dtype=bool),
    )


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"fps": 0.0}, "fps must be"),
        ({"fps": float("nan")}, "fps must be"),
        ({"fps": "fast"}, "fps must be"),
        ({"forces": [PointForce("link9", [0, 0, 0], [1, 0, 0])]}, "unknown link 'link9'"),
        ({"setpoints": np.zeros((2, 1))}, "setpoints must be"),
        ({"setpoints": np.array([[np.nan, 0.0]])}, "setpoints must be finite"),
        ({"log": "empty"}, "the log is empty"),
        ({"log": "nan"}, "not finite"),
        ({"robot": "panda"}, "columns but panda has nq=7"),
    ],
)
def test_bad_arguments_fail_before_any_server(
    planar: Robot,
    panda: Robot,
    planar_log: SimLog,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    change: dict[str, Any],
    message: str,
) -> None:
    def no_server(*args: Any, **kwargs: Any) -> None:
        raise AssertionError("a server was started for invalid arguments")

    monkeypatch.setattr(meshcat_client.LoopbackServer, "start", no_server)
    monkeypatch.setattr(meshcat_client.LoopbackServer, "launch", no_server)
    options: dict[str, Any] = {"setpoints": None, "forces": (), "fps": 30.0}
    robot, log = planar, planar_log
    for key, value in change.items():
        if key == "robot":
            robot = panda
        elif key == "log":
            q = np.zeros((0, 3)) if value == "empty" else np.full((3, 3), np.nan)
            log = _log_with(q, planar_log)
        else:
            options[key] = value
    with pytest.raises(ReplayError, match=re.escape(message)):
        export_html(robot, log, tmp_path / "r.html", **options)
    assert not (tmp_path / "r.html").exists()


# ------------------------------------------------------------------------------------------ the server


def test_server_listens_on_loopback_only_and_is_gone_after(
    planar: Robot, planar_log: SimLog, tmp_path: Path, servers: list[Any]
) -> None:
    before_children = children_of(os.getpid())
    before_mine = listens_of(os.getpid())
    export_html(planar, planar_log, tmp_path / "r.html")
    (server,) = servers
    # While it ran: a ZeroMQ and an HTTP socket, both on 127.0.0.1.
    assert len(server.listens) >= 2, server.listens
    assert all(address == "127.0.0.1" for address, _ in server.listens), server.listens
    zmq_port = int(server.zmq_url.rsplit(":", 1)[1])
    assert ("127.0.0.1", zmq_port) in server.listens
    # After: the process is gone, nothing listens on its ports, no child is left, this process listens on nothing new.
    assert server.proc.returncode is not None
    assert not alive(server.proc.pid)
    ports = {port for _, port in server.listens}
    assert not [entry for entry in listening().values() if entry[1] in ports]
    assert children_of(os.getpid()) == before_children
    assert listens_of(os.getpid()) == before_mine


def test_server_is_stopped_when_the_export_fails(
    planar: Robot, planar_log: SimLog, tmp_path: Path, servers: list[Any], monkeypatch: pytest.MonkeyPatch
) -> None:
    def broken(self: Any) -> None:
        raise RuntimeError("drawing failed")

    monkeypatch.setattr(scene.SceneBuilder, "trail", broken)
    before_children = children_of(os.getpid())
    with pytest.raises(RuntimeError, match="drawing failed"):
        export_html(planar, planar_log, tmp_path / "r.html")
    (server,) = servers
    assert server.proc.returncode is not None and not alive(server.proc.pid)
    assert children_of(os.getpid()) == before_children
    assert not (tmp_path / "r.html").exists()
    assert list(tmp_path.iterdir()) == []  # no temporary file left either


def test_server_that_does_not_start_is_reported(monkeypatch: pytest.MonkeyPatch) -> None:
    failing = [sys.executable, "-c", "import sys; sys.exit('no meshcat here')"]
    monkeypatch.setattr(meshcat_client, "server_command", lambda: failing)
    with pytest.raises(ReplayError, match=r"(?s)exited with code 1 before it started.*no meshcat here"):
        meshcat_client.static_scene(lambda vis: None)


# ------------------------------------------------------------------------------------------ rendering


def render_both(first: tuple[Path, Path], second: tuple[Path, Path]) -> tuple[Path, Path]:
    """Screenshots of two pages (page, png), taken at the same time by two browsers."""
    browser = chromium()
    with ThreadPoolExecutor(max_workers=2) as pool:
        shots = [pool.submit(screenshot, page, png, size=WINDOW, chromium=browser) for page, png in (first, second)]
        return shots[0].result(), shots[1].result()


def render_pair(name: str, robot: Robot, log: SimLog, setpoints: np.ndarray, folder: Path) -> tuple[Path, Path]:
    """Screenshots of the replay and of the same replay without the robot (same camera, grid, trail, marks)."""
    drawn = export_html(robot, log, folder / f"{name}.html", setpoints=setpoints)
    bare = folder / f"{name}-no-robot.html"
    bare.write_text(replay.replay_page(robot, log, setpoints, (), 30.0, None, draw_robot=False), encoding="utf-8")
    return render_both((drawn, drawn.with_suffix(".png")), (bare, bare.with_suffix(".png")))


@pytest.fixture(scope="module")
def empty_scene(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """Two screenshots of an empty meshcat scene."""
    folder = tmp_path_factory.mktemp("empty")
    page = folder / "empty.html"
    page.write_text(meshcat_client.static_scene(lambda vis: None), encoding="utf-8")
    return render_both((page, folder / "a.png"), (page, folder / "b.png"))


def test_empty_scene_renders_the_same_twice(empty_scene: tuple[Path, Path]) -> None:
    fraction = changed(*empty_scene)
    print(f"empty scene vs empty scene: {fraction:.5f} of the pixels changed")
    assert fraction == 0.0


def test_planar_robot_is_drawn(
    planar: Robot, planar_log: SimLog, tmp_path: Path, empty_scene: tuple[Path, Path]
) -> None:
    drawn, bare = render_pair("planar", planar, planar_log, np.array([[2.5, 1.5]]), tmp_path)
    fraction = changed(drawn, bare)
    print(f"planar: {fraction:.4f} of the pixels changed by the robot; {changed(drawn, empty_scene[0]):.4f} vs empty")
    assert fraction >= MIN_ROBOT_PIXELS


def test_panda_is_drawn(panda: Robot, panda_log: SimLog, tmp_path: Path, empty_scene: tuple[Path, Path]) -> None:
    x0 = panda.ee_pose(PANDA_READY)[0]
    drawn, bare = render_pair("panda", panda, panda_log, x0[None, :], tmp_path)
    fraction = changed(drawn, bare)
    print(f"Panda: {fraction:.4f} of the pixels changed by the robot; {changed(drawn, empty_scene[0]):.4f} vs empty")
    assert fraction >= MIN_ROBOT_PIXELS


def test_screenshot_script_renders_a_replay(planar_html: Path, tmp_path: Path) -> None:
    chromium()
    out = tmp_path / "readme.png"
    result = subprocess.run(
        ["bash", str(ROOT / "scripts" / "screenshot.sh"), str(out), str(planar_html), "800x600"],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    assert Image.open(out).size == (800, 600)


def test_screenshot_without_chromium_says_how_to_install(
    planar_html: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(screenshot_module.shutil, "which", lambda name: None)
    with pytest.raises(ReplayError, match=r"scripts/install_chromium\.sh"):
        screenshot(planar_html, tmp_path / "x.png")


def test_install_script_is_valid_bash() -> None:
    script = ROOT / "scripts" / "install_chromium.sh"
    assert os.access(script, os.X_OK)
    subprocess.run(["bash", "-n", str(script)], check=True)
    if shutil.which("chromium"):  # installed: the script only says so
        result = subprocess.run(["bash", str(script)], capture_output=True, text=True, check=True)
        assert "already installed" in result.stdout

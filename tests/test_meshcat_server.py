"""The loopback meshcat server as a program, and its client: loopback only, gone after, errors reported."""

from __future__ import annotations

import subprocess
import sys

import meshcat.geometry as mg
import pytest

from nsppc.viz import meshcat_server
from nsppc.viz.errors import ReplayError
from nsppc.viz.meshcat_client import LoopbackServer, server_command, static_scene


def test_only_loopback_hosts_are_accepted() -> None:
    assert meshcat_server.parse_args([]).host == "127.0.0.1"
    assert meshcat_server.parse_args(["--host", "127.0.0.2"]).host == "127.0.0.2"
    with pytest.raises(SystemExit):
        meshcat_server.parse_args(["--host", "0.0.0.0"])


def test_the_module_runs_with_python_m_and_exits_when_its_input_closes() -> None:
    proc = subprocess.Popen(
        [sys.executable, "-m", "nsppc.viz.meshcat_server"],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    try:
        assert proc.stdout is not None and proc.stdin is not None
        zmq_line, web_line = proc.stdout.readline(), proc.stdout.readline()
        assert zmq_line.startswith("zmq_url=tcp://127.0.0.1:"), zmq_line
        assert web_line.startswith("web_url=http://127.0.0.1:"), web_line
        proc.stdin.close()  # the parent goes away
        assert proc.wait(timeout=30) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_the_default_command_runs_the_module_file_without_the_package_path() -> None:
    command = server_command()
    assert command[0] == sys.executable and "-P" in command
    assert command[command.index("--host") + 1] == "127.0.0.1"
    assert command[3].endswith("meshcat_server.py")


def test_a_launched_server_serves_a_scene_and_is_left_to_its_owner() -> None:
    server = LoopbackServer.launch()
    try:
        page = static_scene(lambda vis: vis["box"].set_object(mg.Box([0.1, 0.2, 0.3])), server)
        assert "MeshCat.Viewer" in page and page.count("fetch(") >= 1
        assert server.running  # the caller's server is not stopped by the export
        assert server.zmq_url.startswith("tcp://127.0.0.1:")
    finally:
        server.stop()
    assert not server.running
    server.stop()  # twice is fine


def test_a_server_that_prints_a_foreign_address_is_refused_and_stopped() -> None:
    script = "print('zmq_url=tcp://10.0.0.1:6000'); print('web_url=http://10.0.0.1:7000/static/'); input()"
    with pytest.raises(ReplayError, match=r"not an address on 127\.0\.0\.1"):
        LoopbackServer.start(command=[sys.executable, "-c", script])


def test_a_server_that_does_not_start_in_time_is_reported() -> None:
    with pytest.raises(ReplayError, match=r"did not start within 0\.5 s"):
        LoopbackServer.start(timeout=0.5, command=[sys.executable, "-c", "import time; time.sleep(30)"])

"""meshcat's static page rewritten: its drawing commands run inline, in order, and it is given a title."""

from __future__ import annotations

from nsppc.viz.html_page import synchronous_commands, with_title

VIEWER = 'var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));'


def fetch(data: str) -> str:
    return (
        f'\nfetch("data:application/octet-binary;base64,{data}")\n'
        "    .then(res => res.arrayBuffer())\n"
        "    .then(buffer => viewer.handle_command_bytearray(new Uint8Array(buffer)));\n"
    )


PAGE = f"<html><head> <title>MeshCat</title> </head><script>{VIEWER}{fetch('AAEC')}{fetch('A+/=')}</script></html>"


def test_commands_run_inline_in_order() -> None:
    page = synchronous_commands(PAGE)
    assert "fetch(" not in page
    assert page.index('nsppcRun("AAEC");') < page.index('nsppcRun("A+/=");')
    assert page.index("function nsppcRun(") > page.index(VIEWER)  # defined after the viewer it uses


def test_a_page_of_another_form_is_left_unchanged() -> None:
    assert synchronous_commands("<html>no viewer</html>") == "<html>no viewer</html>"
    no_commands = f"<script>{VIEWER}</script>"
    assert synchronous_commands(no_commands) == no_commands


def test_the_title_replaces_meshcats_and_is_escaped() -> None:
    assert "<title>a &lt;b&gt; &amp; c</title>" in with_title(PAGE, "a <b> & c")
    assert "MeshCat</title>" not in with_title(PAGE, "x")
    assert with_title("<html><head></head></html>", "run") == "<html><head><title>run</title></head></html>"

"""meshcat's static page made self-sufficient at load: its drawing commands run inline, and it gets a title.

meshcat's static export decodes each drawing command from a ``data:`` URL with ``fetch``, whose callbacks run
after the page's load event (seconds later for large meshes): a screenshot taken at load, or a slow machine,
would show an empty scene first. :func:`synchronous_commands` rewrites the page so that every command is
decoded and run in order while the page loads; :func:`with_title` names the page.
"""

from __future__ import annotations

import html
import re

__all__ = ["synchronous_commands", "with_title"]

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


def synchronous_commands(page: str) -> str:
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


def with_title(page: str, title: str) -> str:
    """The page with ``title`` (HTML-escaped) as its title, replacing meshcat's or added to the head."""
    tag = f"<title>{html.escape(title)}</title>"
    if "<title>MeshCat</title>" in page:
        return page.replace("<title>MeshCat</title>", tag, 1)
    return page.replace("<head>", "<head>" + tag, 1)

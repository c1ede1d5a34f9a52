"""3D view of the folded manipulator with meshcat: live in a notebook, or as an HTML file.

Three settings, one scene (:class:`~origami_lab.viewer.scene.ManipulatorScene`; a stack of
modules: :class:`~origami_lab.viewer.stack.StackScene` and ``StackViewer``):

(a) **local Jupyter** — ``v = ManipulatorViewer()`` serves the page on 127.0.0.1 from a
    background thread; ``v`` (or ``display(v.show())``) puts it inline in the cell;
    ``v.update(cfg, ghost=truth)`` moves it.
(b) **JupyterHub / Binder behind jupyter-server-proxy** — the same code: the IFrame loads
    ``$JUPYTERHUB_SERVICE_PREFIX/proxy/<port>/`` (or ``base_url=…``), and the page opens its
    websocket relative to its own address, so the proxy prefix is kept (meshcat's stock
    page connects to the host root and loses it: meshcat-dev/meshcat issue 67,
    RobotLocomotion/drake issue 12645). No zmq server is started.
(c) **no server** — :func:`export_html` writes one self-contained file that plays a
    recorded path from ``file://``.

Any page the student visits could dial the loopback websocket, so the server refuses a
foreign Origin, a DNS-rebound Host, and a websocket without the random key that only its
own page carries (see :mod:`origami_lab.viewer.server` and :mod:`origami_lab.loopback`).

After the first frame only the shape travels: one websocket message per update, 64 bytes
at most, carries the configuration and the ghost, and the page computes the 4×4 of every
moving node itself (see :mod:`origami_lab.viewer.page`; the HTML export records the 4×4s).
"""

from origami_lab.viewer.export import export_html
from origami_lab.viewer.live import ManipulatorViewer, display_url
from origami_lab.viewer.scene import ManipulatorScene, TipTrail, ViewerStyle
from origami_lab.viewer.server import ViewerServer
from origami_lab.viewer.stack import StackScene, StackViewer

__all__ = [
    "ManipulatorScene",
    "ManipulatorViewer",
    "StackScene",
    "StackViewer",
    "TipTrail",
    "ViewerServer",
    "ViewerStyle",
    "display_url",
    "export_html",
]

"""The live lab panel: sliders that move the rig, and the estimate drawn as it streams.

::

    from origami_lab.widgets import LabPanel

    panel = LabPanel()          # a rig chooser (mock:// or the Arduino's port), the sliders,
    panel                       # readouts, a live plot and the 3D view; last line of a cell

The panel is a widget layout over one :class:`~origami_lab.live_lab.LiveLab`, the lab's
logic without widgets (targets, reachability, the control step; tested on its own): a
slider sets target tendon lengths (or a bend, through inverse kinematics), and on every
tick the lab compares them with the lengths reconstructed from the threads' resistance
and sets the motors. The loop closes on the *proprioceptive estimate*, as the paper's
conclusion asks; on the mock the plant's truth is drawn as an orange ghost beside the
estimate, so the sensing error shows.

One tick, :meth:`LabPanel.step`, is the lab's step (read → reconstruct → control), then
viewer → plot → readouts. While streaming, one background thread calls it a few times a
second (as TCLab's widget updates from a periodic callback), so no cell blocks and the
sliders stay alive; tests and headless notebooks call :meth:`~LabPanel.step` themselves
instead. Slider callbacks only set the target: nothing is written to the rig from a
callback, and the motor command goes out at most once per ``command_interval`` of the
rig's clock.

What a tick costs the kernel is kept small, since a hub runs one panel per student: the
3D view and the live plot are drawn by the browser (the kernel sends a frame of
transforms and a row of numbers to the viewer's server, see
:mod:`origami_lab.viewer.plot`), and the readouts are refreshed a few times a second. Both
are one page in one frame (the plot above the 3D view), fed by one websocket that carries
a tick's frame and row in one message.

Threads: the updater thread reads the rig, controls and feeds the viewer, so a cell that
blocks the kernel does not stop the rig or the 3D view. Widgets are only ever changed on
the thread that built the panel (the kernel's event loop): the updater hands its changes
to that loop (latest wins), because ipykernel 7.0.x cannot send a widget's message from
another thread (``LookupError: <ContextVar name='shell_parent'>``, ipython/ipykernel#1450).

:class:`~origami_lab.live_lab.RateLimiter`, :func:`~origami_lab.live_lab.reach_interval`
and :func:`~origami_lab.live_lab.mock_calibration` live in :mod:`origami_lab.live_lab`;
they are importable from here too.
"""

from __future__ import annotations

import asyncio
import contextvars
import html
import threading
import time
from pathlib import Path

import numpy as np

from origami_lab import experiments, kinematics
from origami_lab.calibration import TendonMaps
from origami_lab.geometry import ManipulatorGeometry, StackGeometry
from origami_lab.live_lab import LiveLab, RateLimiter, mock_calibration, reach_interval
from origami_lab.reconstruction import Estimator
from origami_lab.rig import list_ports

__all__ = [
    "MOCK_URL",
    "SIM_CHIP",
    "USB_BROWSER",
    "LabPanel",
    "LiveLab",
    "RateLimiter",
    "chooser_url",
    "mock_calibration",
    "reach_interval",
]

MOCK_URL = "mock://?seed=1&speed=1"
"""The default rig: the simulated rig in real time (see :mod:`origami_lab.rig.protocol_mock`)."""
USB_BROWSER = "webserial:// (USB board in this browser)"
"""The chooser's entry for the Uno on the student's laptop (Web Serial, through the page)."""
SIM_CHIP = "sim://?seed=1 (the firmware on a simulated chip)"
"""The chooser's entry for the real firmware on simavr (needs the AVR toolchain here)."""


def chooser_url(entry: str) -> str:
    """The URL of a chooser entry: its first word (``"webserial:// (USB …)"`` → ``webserial://``)."""
    return entry.strip().split(" (", 1)[0].strip()


VIEW_HEIGHT = 420
"""Height of the 3D view under the live plot in the panel's frame [px] (as ``show()``'s)."""
ECHO_MEMORY = 4
"""Values the panel set on a slider that a browser may still echo back (see ``_echo``)."""
ECHO_WINDOW_S = 120.0
"""[s] How long after the panel set a slider's value its echo is still expected (a cell
that blocks the kernel delays it)."""

_COLOURS = {"info": "#1f2328", "ok": "#1a7f37", "warn": "#9a6700", "error": "#cf222e"}


class LabPanel:
    """Sliders, readouts, a live plot and the 3D view of a rig, in one ipywidgets panel.

    Parameters
    ----------
    rig : origami_lab.rig.Rig, optional
        An open rig to use; else choose one in the panel and press *Connect*.
    viewer : ManipulatorViewer, False or None
        The 3D view to drive; ``None`` starts a new one (closed with the panel),
        ``False`` shows none.
    url : str
        The rig the chooser starts on: ``mock://…`` or a port (``/dev/ttyACM0``, ``COM3``).
    geometry : ManipulatorGeometry or StackGeometry, optional
        Default ``ManipulatorGeometry()``; the slider ranges follow its rest length and
        stroke, the number of tendon sliders its tendons. A stack
        (``geometry=StackGeometry.uniform(2)`` with ``url="mock://?modules=2"``) gets a
        θ, φ, ΔL slider per module, and the 3D view draws the stack
        (:class:`~origami_lab.viewer.StackViewer`). Every panel has a *tip (IK)* tab:
        x, y, z of a tip target, solved by the (stack's) inverse kinematics.
    maps : TendonMaps, optional
        The rig's calibration (notebook 03, :meth:`TendonMaps.load`). Default: the mock's,
        :func:`mock_calibration`. A real board needs its own.
    chain : ReadoutChain, optional
        Counts → ohms; default: the rig's, from its HELLO (:attr:`Rig.chain
        <origami_lab.rig.Rig.chain>`).
    estimator : Estimator, optional
        Instead of ``maps``/``chain``/``geometry``: the whole estimator. Its ``fs_hz`` is
        the stream rate.
    controller : TendonController, optional
        Default ``TendonController()``.
    rate_hz : int
        Sample rate asked of the rig [Hz] (when no ``estimator`` is given).
    refresh_hz : float
        Ticks per second of the background updater.
    command_interval : float
        Shortest time between two motor commands [s] of the rig's clock (board time, so
        a ``speed=max`` mock is limited in its own time).
    readout_interval : float
        Shortest wall time between two refreshes of the readouts [s].
    plot_window : float
        Time shown by the live plot [s] (the browser draws it from the rows it is sent).
    connect_timeout : float
        How long *Connect* waits for the board's HELLO [s].
    record_path : str
        Default file for *Record*.

    Attributes
    ----------
    lab : LiveLab
        The logic: rig, target, estimate, control step. The attributes below are its.
    n_tendons : int
        Tendons (and sliders, motors), from the geometry.
    target : ndarray (n_tendons,) or None
        Target tendon lengths [m]; None leaves the motors off.
    estimate : Trajectory or None
        The last block reconstructed (``estimate.lengths[-1]`` is the newest estimate).
    message : str
        The text of the status line (errors, what the panel did).
    frame : ipywidgets.HTML
        The one frame of the live plot and, below it, the 3D view (the server's panel page,
        ``/panel/``), or of the plot alone (``/plot/``) without a 3D view.
    """

    def __init__(
        self,
        rig=None,
        viewer=None,
        *,
        url: str = MOCK_URL,
        geometry: ManipulatorGeometry | None = None,
        maps: TendonMaps | None = None,
        chain=None,
        estimator: Estimator | None = None,
        controller: experiments.TendonController | None = None,
        rate_hz: int = 50,
        refresh_hz: float = 20.0,
        command_interval: float = 0.05,
        readout_interval: float = 0.25,
        plot_window: float = 20.0,
        connect_timeout: float = 3.0,
        record_path: str = "live_rig.rec",
    ) -> None:
        if not refresh_hz > 0:
            raise ValueError(f"refresh_hz must be positive, got {refresh_hz!r} Hz")
        self._ui = _KernelLoop()
        self.lab = LiveLab(
            geometry=geometry,
            maps=maps,
            chain=chain,
            estimator=estimator,
            controller=controller,
            rate_hz=rate_hz,
            command_interval=command_interval,
            history_window=plot_window,
            connect_timeout=connect_timeout,
            on_message=self._show_status,
            on_state=self._update_buttons,
        )
        self.refresh_hz = float(refresh_hz)
        self.readout_interval = float(readout_interval)
        self.plot_window = float(plot_window)
        self._halt = threading.Event()
        self._thread: threading.Thread | None = None
        self._syncing = False
        # id(slider) → [(value, monotonic time)] the panel set on it, not yet echoed
        self._sent: dict[int, list[tuple[float, float]]] = {}
        self._last_readout = -np.inf

        self._own_viewer = viewer is None
        if viewer is None:
            if isinstance(self.geometry, StackGeometry):
                from origami_lab.viewer.stack import StackViewer

                viewer = StackViewer(self.geometry)
            else:
                from origami_lab.viewer import ManipulatorViewer

                viewer = ManipulatorViewer(self.geometry)
        self.viewer = viewer or None
        # the live plot goes through the 3D view's server, or a server of its own
        self._own_plot_server = self.viewer is None
        if self.viewer is None:
            from origami_lab.viewer import ViewerServer

            self._plot_server = ViewerServer(scene=False)
        else:
            self._plot_server = self.viewer.server
        self._plot_server.set_plot(self._plot_layout())

        self._build_widgets(url, record_path)
        if rig is not None:
            self._adopt(rig)
        else:
            self._say("Choose a rig and press Connect (mock:// is the simulated rig).")

    # ------------------------------------------------------------ the lab's state

    rig = property(lambda self: self.lab.rig, doc="The open rig, or None.")
    streaming = property(lambda self: self.lab.streaming, doc="True while the rig streams.")
    target = property(lambda self: self.lab.target, doc="Target tendon lengths [m], or None.")
    estimate = property(lambda self: self.lab.estimate, doc="The last block reconstructed.")
    duties = property(lambda self: self.lab.duties, doc="The last duties sent.")
    message = property(lambda self: self.lab.message, doc="The status line's text.")
    n_steps = property(lambda self: self.lab.n_steps, doc="Ticks that read samples.")
    n_tendons = property(lambda self: self.lab.n_tendons, doc="Tendons, from the geometry.")
    n_modules = property(lambda self: self.lab.n_modules, doc="Modules, from the geometry.")
    stack = property(lambda self: self.lab.stack, doc="The geometry as a stack.")
    geometry = property(lambda self: self.lab.geometry, doc="The manipulator's geometry.")
    estimator = property(lambda self: self.lab.estimator, doc="Counts → shape.")
    controller = property(lambda self: self.lab.controller, doc="Estimate, target → duties.")
    rate_hz = property(lambda self: self.lab.rate_hz, doc="Sample rate asked of the rig [Hz].")
    connect_timeout = property(
        lambda self: self.lab.connect_timeout, doc="How long Connect waits for HELLO [s]."
    )

    # ------------------------------------------------------------------ widgets

    def _build_widgets(self, url: str, record_path: str) -> None:
        import ipywidgets as w

        st = self.stack
        lo_mm, hi_mm = st.min_tendon_lengths * 1e3, st.rest_lengths * 1e3
        self.url_box = w.Combobox(
            value=url,
            options=self._url_options(url),
            description="rig",
            ensure_option=False,
            layout=w.Layout(width=f"{min(max(320, 120 + 10 * len(url)), 640)}px"),  # url in full
        )
        self.ports_button = w.Button(
            description="↻ ports", tooltip="look for boards again", layout=w.Layout(width="80px")
        )
        self.connect_button = w.Button(description="Connect", button_style="primary")
        self.disconnect_button = w.Button(description="Disconnect")
        self.start_button = w.Button(description="Start streaming", button_style="success")
        self.stop_button = w.Button(description="Stop streaming")
        self.stop_motors_button = w.Button(description="Stop motors", button_style="danger")
        self.record_box = w.Text(
            value=record_path, description="file", layout=w.Layout(width="260px")
        )
        self.record_button = w.ToggleButton(description="● Record", value=False)
        slider = {
            "continuous_update": True,
            "readout_format": ".1f",
            "layout": w.Layout(width="440px"),
            "style": {"description_width": "110px"},
        }
        self.tendon_sliders = [
            w.FloatSlider(
                value=hi_mm[i],
                min=lo_mm[i],
                max=hi_mm[i],
                step=0.1,
                description=f"tendon {i + 1} [mm]",
                **slider,
            )
            for i in range(self.n_tendons)
        ]
        many = self.n_modules > 1

        def module_sliders(k: int, m: ManipulatorGeometry) -> dict:
            tag = f"{k + 1}" if many else ""
            return {
                "theta": w.FloatSlider(
                    value=0.0, min=0.0, max=45.0, step=0.5, description=f"θ{tag} [deg]", **slider
                ),
                "phi": w.FloatSlider(
                    value=90.0, min=-180.0, max=180.0, step=1.0, description=f"φ{tag} [deg]",
                    **slider,
                ),
                "delta_L": w.FloatSlider(
                    value=0.0, min=-m.stroke * 1e3, max=0.0, step=0.5,
                    description=f"ΔL{tag} [mm]", **slider,
                ),
            }  # fmt: skip

        self.module_sliders = [module_sliders(k, m) for k, m in enumerate(st.modules)]
        """One dict of θ, φ, ΔL sliders per module, base first."""
        self.config_sliders = self.module_sliders[0]  # the one module's, as before
        # Each start value sits on its slider's grid of steps from its min (x, y: 0; z: the
        # rest height, the max), so the browser's snap only rounds it; the value it sends
        # back (late, too) is an echo (_echo), not a command.
        step = 0.5
        reach = step * np.ceil(0.6 * st.rest_height * 1e3 / step)
        top = st.rest_height * 1e3
        self.tip_sliders = {
            a: w.FloatSlider(
                value=v, min=lo, max=hi, step=step, description=f"tip {a} [mm]", **slider
            )
            for a, v, lo, hi in (
                ("x", 0.0, -reach, reach),
                ("y", 0.0, -reach, reach),
                ("z", top, top - reach, top),
            )
        }
        self.usb_box = w.VBox([])  # the Connect USB board page, when the chooser says so
        self.url_box.observe(lambda change: self._show_usb(change["new"]), names="value")
        self._show_usb(url)
        self.status = w.HTML()
        self.readouts = w.HTML()
        from origami_lab.viewer.live import frame_html
        from origami_lab.viewer.plot import PANEL_PLOT_HEIGHT

        # one frame: the plot alone, or the panel's page (the plot above the 3D view)
        if self.viewer is None:
            path, height, what, base_url = "plot/", PANEL_PLOT_HEIGHT, "the live plot", None
        else:
            path, what, base_url = "panel/", "the live plot and 3D view", self.viewer.base_url
            height = PANEL_PLOT_HEIGHT + VIEW_HEIGHT
        self.frame = w.HTML(
            frame_html(self._plot_server.port, path, height=height, base_url=base_url, what=what),
            layout=w.Layout(width="100%"),
        )

        self.ports_button.on_click(lambda _: self.refresh_ports())
        self.connect_button.on_click(lambda _: self.connect())
        self.disconnect_button.on_click(lambda _: self.disconnect())
        self.start_button.on_click(lambda _: self.start_streaming())
        self.stop_button.on_click(lambda _: self.stop_streaming())
        self.stop_motors_button.on_click(lambda _: self.stop_motors())
        self.record_button.observe(self._on_record_button, names="value")
        for s in self.tendon_sliders:
            s.observe(self._on_tendon_slider, names="value")
        for sliders in self.module_sliders:
            for s in sliders.values():
                s.observe(self._on_config_slider, names="value")
        for s in self.tip_sliders.values():
            s.observe(self._on_tip_slider, names="value")
        for s in self._all_sliders():
            self._remember_sent(s, s.value)  # a browser may echo the start value, snapped

        config_box = [
            w.VBox(([w.HTML(f"<b>module {k + 1}</b>")] if many else []) + list(sliders.values()))
            for k, sliders in enumerate(self.module_sliders)
        ]
        tabs = w.Tab(
            children=[
                w.VBox(self.tendon_sliders),
                w.VBox(config_box),
                w.VBox(list(self.tip_sliders.values())),
            ]
        )
        tabs.set_title(0, "tendons")
        tabs.set_title(1, "modules (IK)" if many else "configuration (IK)")
        tabs.set_title(2, "tip (IK)")
        self.tabs = tabs
        self.widget = w.VBox(
            [
                w.HBox(
                    [self.url_box, self.ports_button, self.connect_button, self.disconnect_button]
                ),
                w.HBox(
                    [
                        self.start_button,
                        self.stop_button,
                        self.stop_motors_button,
                        self.record_box,
                        self.record_button,
                    ]
                ),
                self.usb_box,
                self.status,
                w.HBox([tabs, self.readouts]),
                self.frame,
            ]
        )
        self._update_buttons()

    def _all_sliders(self) -> list:
        """Every slider of the panel: tendons, modules, tip."""
        per_module = [s for sliders in self.module_sliders for s in sliders.values()]
        return [*self.tendon_sliders, *per_module, *self.tip_sliders.values()]

    def _show_usb(self, entry: str) -> None:
        """Show the bridge page's Connect USB board button while webserial:// is chosen."""
        if not chooser_url(entry).startswith("webserial:"):
            self.usb_box.children = []
            return
        if not self.usb_box.children:
            from origami_lab.rig import webserial

            self.usb_box.children = [webserial.bridge().widget()]

    def _url_options(self, current: str) -> list[str]:
        options = [MOCK_URL, "mock://?seed=1&speed=max", USB_BROWSER, SIM_CHIP]
        try:
            options += [p.device for p in list_ports()]
        except Exception as e:  # pragma: no cover - depends on the machine's serial stack
            self._say(f"could not list serial ports: {e}", "warn")
        if current not in options:
            options.append(current)
        return options

    def _update_buttons(self) -> None:
        if not hasattr(self, "start_button"):  # the lab spoke before the widgets exist
            return
        connected, streaming = self.rig is not None, self.streaming
        disabled = {
            self.connect_button: False,
            self.disconnect_button: not connected,
            self.start_button: not connected or streaming,
            self.stop_button: not streaming,
            self.stop_motors_button: not connected,
            self.record_button: not connected,
        }

        def apply() -> None:
            for button, value in disabled.items():
                button.disabled = value

        self._ui.set("buttons", apply)

    def _say(self, text: str, level: str = "info") -> None:
        self.lab.say(text, level)

    def _show_status(self, text: str, level: str) -> None:
        """The lab's ``on_message``: its message on the status line."""
        colour = _COLOURS.get(level, _COLOURS["info"])
        if hasattr(self, "status"):
            value = f'<span style="color:{colour}">{html.escape(text)}</span>'
            self._ui.set("status", lambda: setattr(self.status, "value", value))

    def _repr_mimebundle_(self, **kwargs):
        return self.widget._repr_mimebundle_(**kwargs)

    # ------------------------------------------------------------------- the rig

    def refresh_ports(self) -> list[str]:
        """Look for boards again; returns the chooser's options."""
        self.url_box.options = self._url_options(self.url_box.value)
        boards = [
            o for o in self.url_box.options if not o.startswith(("mock:", "webserial:", "sim:"))
        ]
        self._say(
            f"boards found: {', '.join(boards)}"
            if boards
            else "no Arduino found on "
            "the serial ports (is it plugged in? on Linux, are you in 'dialout'?)"
        )
        return list(self.url_box.options)

    def connect(self, url: str | None = None) -> bool:
        """Open the rig at ``url`` (default: the chooser's); True on success.

        A board that does not answer, a port that cannot be opened or a firmware that
        speaks another protocol leaves the panel disconnected with the reason in
        :attr:`message`.
        """
        url = chooser_url(self.url_box.value if url is None else url)
        if self.rig is not None:
            self.disconnect()
        if url.startswith("webserial:"):
            self._show_usb(url)
            from origami_lab.rig import webserial

            if not webserial.bridge().has_board:
                self._say(webserial.bridge().explain() + "; then press Connect again.", "warn")
                return False
        ok = self.lab.connect(url)
        if ok:
            self._new_plot()
        return ok

    def _adopt(self, rig) -> None:
        if self.lab.adopt(rig):
            self._new_plot()

    def _new_plot(self) -> None:
        """An empty live plot for the rig now connected (whose legend names a truth only
        if the rig has one: a simulated rig)."""
        self._plot_server.set_plot(self._plot_layout())

    def disconnect(self) -> None:
        """Stop the updater, the motors, the stream and any recording; close the rig."""
        self.stop_updates()
        self.lab.disconnect()
        if self.record_button.value:
            self._sync_record_button(False)

    def start_streaming(self, background: bool = True) -> None:
        """Ask the rig for samples at ``rate_hz``; with ``background``, start the updater.

        Without ``background`` nothing happens until :meth:`step` is called.
        """
        with self.lab.lock:
            if not self.lab.start():
                return
            self._clear_plot()
        if background:
            self.start_updates()

    def stop_streaming(self) -> None:
        """Stop the updater, the motors (no estimate, no control) and the stream."""
        self.stop_updates()
        self.lab.stop()

    def stop_motors(self) -> None:
        """Forget the target and stop every motor now."""
        self.lab.stop_motors()

    # ---------------------------------------------------------------- recording

    def start_recording(self, path=None) -> Path | None:
        """Record everything the rig sends to ``path`` (default: the panel's file box).

        The header keeps the panel's calibration, so ``reconstruct`` can read it back.
        """
        path = self.lab.start_recording(self.record_box.value if path is None else path)
        if path is not None:
            self._sync_record_button(True)
        return path

    def stop_recording(self) -> None:
        """Close the recording, if any."""
        self.lab.stop_recording()
        self._sync_record_button(False)
        self._say(f"Recording saved to {self.record_box.value}.")

    def _sync_record_button(self, value: bool) -> None:
        self._syncing = True
        try:
            self.record_button.value = value
        finally:
            self._syncing = False

    def _on_record_button(self, change) -> None:
        if self._syncing:
            return
        if change["new"]:
            if self.start_recording() is None:
                self._sync_record_button(False)
        else:
            self.stop_recording()

    # ------------------------------------------------------------------ sliders

    def set_target(self, lengths) -> None:
        """Target tendon lengths [m] (n_tendons,), each within [rest − stroke, rest]
        (:meth:`LiveLab.set_target <origami_lab.live_lab.LiveLab.set_target>`)."""
        self.lab.set_target(lengths)

    def _echo(self, change) -> bool:
        """True for a browser's echo of a value the panel set itself.

        The slider in the browser snaps a value it is sent to its step and may send the
        snapped value back; taken as a new command it would move the target by up to half
        a step and bounce between the two kinds of sliders. An echo can come late: a
        slider drawn by one cell reports its start value only once the kernel is free,
        after the next cell has moved it (the tip sliders of a stack, moved by a scripted
        run, then fought the other sliders). So a change within half a step of any of the
        last :data:`ECHO_MEMORY` values the panel set in the last :data:`ECHO_WINDOW_S`
        (the start value included) is an echo, and uses that value and the older ones up.
        """
        slider, now = change["owner"], time.monotonic()
        sent = [(v, t) for v, t in self._sent.get(id(slider), []) if now - t < ECHO_WINDOW_S]
        for i in range(len(sent) - 1, -1, -1):
            if abs(change["new"] - sent[i][0]) <= 0.5 * slider.step + 1e-9:
                self._sent[id(slider)] = sent[i + 1 :]  # that one and every older one echoed
                return True
        self._sent[id(slider)] = sent
        return False

    def _on_tendon_slider(self, change) -> None:
        if self._syncing or self._echo(change):
            return
        lengths = np.array([s.value for s in self.tendon_sliders]) * 1e-3
        self.set_target(lengths)
        self._show_configs(lengths)
        self._show_tip(lengths)

    def _show_configs(self, lengths) -> None:
        """Set the module sliders to the configuration of tendon lengths [m]."""
        cfgs = kinematics.stack_tendons_to_configs(lengths, self.stack)
        for k, (s, m) in enumerate(zip(self.module_sliders, self.stack.modules, strict=True)):
            self._set_sliders(s["theta"], np.degrees(cfgs.theta[k]))
            if cfgs.theta[k] > 1e-6:  # φ means nothing for a straight tube: leave it
                self._set_sliders(s["phi"], np.degrees(cfgs.phi[k]))
            self._set_sliders(s["delta_L"], (cfgs.L[k] - m.rest_length) * 1e3)

    def _show_tip(self, lengths) -> None:
        """Set the tip sliders to the tip of tendon lengths [m]."""
        cfgs = kinematics.stack_tendons_to_configs(lengths, self.stack)
        tip = kinematics.stack_tip_position(cfgs, self.stack) * 1e3
        for a, x in zip("xyz", tip, strict=True):
            self._set_sliders(self.tip_sliders[a], x)

    def _on_config_slider(self, change) -> None:
        if self._syncing or self._echo(change):
            return
        values = [
            [f(s[key].value) for s in self.module_sliders]
            for key, f in (
                ("theta", np.radians),
                ("phi", np.radians),
                ("delta_L", lambda mm: mm * 1e-3),
            )
        ]
        if self.n_modules == 1:
            values = [v[0] for v in values]
        self.set_config(*values)

    def _on_tip_slider(self, change) -> None:
        if self._syncing or self._echo(change):
            return
        self.set_tip(np.array([self.tip_sliders[a].value for a in "xyz"]) * 1e-3)

    def set_tip(self, tip) -> bool:
        """Target a tip position [m] (3,) by inverse kinematics
        (:meth:`LiveLab.set_tip <origami_lab.live_lab.LiveLab.set_tip>`): False, the
        target unchanged and the reason in :attr:`message` when it is out of reach."""
        if not self.lab.set_tip(tip):
            return False
        for s, x in zip(self.tendon_sliders, self.target, strict=True):
            self._set_sliders(s, x * 1e3)
        self._show_configs(self.target)
        for a, x in zip("xyz", np.asarray(tip, dtype=float) * 1e3, strict=True):
            self._set_sliders(self.tip_sliders[a], x)
        return True

    def set_config(self, theta, phi, delta_L) -> bool:
        """Target the configuration (θ [rad], φ [rad], ΔL [m]) through inverse kinematics;
        for a stack, one of each per module (base first) or one for all.

        Returns False, leaves the target as it was and says why in :attr:`message` when
        a tendon would leave its travel [rest − stroke, rest]
        (:meth:`LiveLab.why_not <origami_lab.live_lab.LiveLab.why_not>`).
        """
        if not self.lab.set_config(theta, phi, delta_L):
            return False
        for s, x in zip(self.tendon_sliders, self.target, strict=True):
            self._set_sliders(s, x * 1e3)
        n = self.n_modules
        for name, value in (
            ("theta", np.degrees(theta)),
            ("phi", np.degrees(phi)),
            ("delta_L", np.asarray(delta_L) * 1e3),
        ):
            for s, v in zip(self.module_sliders, np.broadcast_to(value, (n,)), strict=True):
                self._set_sliders(s[name], float(v))
        self._show_tip(self.target)
        return True

    def _set_sliders(self, slider, value: float) -> None:
        value = float(np.clip(value, slider.min, slider.max))
        self._syncing = True
        try:
            slider.value = value
        finally:
            self._syncing = False
        self._remember_sent(slider, value)

    def _remember_sent(self, slider, value: float) -> None:
        sent = self._sent.setdefault(id(slider), [])
        sent.append((float(value), time.monotonic()))
        del sent[:-ECHO_MEMORY]

    # ---------------------------------------------------------------- the loop

    def step(self):
        """One tick: the lab's read → reconstruct → control, then viewer → plot → readouts
        (when due).

        Returns the block reconstructed (a ``Trajectory``) or None when there was nothing
        to read. Safe to call from any thread; the updater calls it ``refresh_hz`` times a
        second.
        """
        with self.lab.lock:
            tick = self.lab.step()
            if tick is None:
                return None
            if self.rig is None:  # lost while sending the command
                return tick.part
            # the frame and the row go out together, in one wake-up of the server's thread
            with self._plot_server.together():
                self._draw(tick.part, tick.truth)
                rows = (
                    self._plot_row(tick)
                    if tick.rows == 1
                    else _plot_rows(**self.lab.history(tick.rows))
                )
                self._plot_server.plot_rows(rows)
                now = time.monotonic()
                if now - self._last_readout >= self.readout_interval:
                    self._last_readout = now
                    text = self._readouts_html(tick.part, tick.block, tick.truth)
                    self._ui.set("readouts", lambda: setattr(self.readouts, "value", text))
        return tick.part

    def _clear_plot(self) -> None:
        self._plot_server.plot_rows(np.zeros((0, 1 + 3 * self.n_tendons + 4)), clear=True)

    def _plot_layout(self) -> dict:
        from origami_lab.plots import TENDON_COLOURS
        from origami_lab.viewer.plot import plot_layout

        st = self.stack
        return plot_layout(
            self.n_tendons,
            TENDON_COLOURS,
            ylim_mm=(st.min_tendon_lengths.min() * 1e3 - 2, st.rest_lengths.max() * 1e3 + 2),
            tip_half_width_mm=0.4 * st.rest_height * 1e3,  # one module's tip stays within ~45 mm
            window_s=self.plot_window,
            truth=getattr(self.rig, "truth_source", None) is not None,
        )

    def _plot_row(self, tick) -> np.ndarray:
        """The live plot's row of a tick: the row :meth:`LiveLab.step` just added to the
        history (NaN for no target, no truth), as :func:`_plot_rows` lays it out."""
        part, truth = tick.part, tick.truth
        nan_n = np.full(self.n_tendons, np.nan)
        return _plot_rows(
            t=part.t[-1],
            lengths=part.lengths[-1],
            target=nan_n if self.target is None else self.target,
            true_lengths=nan_n if truth is None else truth.lengths,
            tip=part.tip[-1],
            true_tip=np.full(3, np.nan) if truth is None else truth.tip,
        )

    def _draw(self, part, truth) -> None:
        if self.viewer is None:
            return
        cfg = kinematics.Config(*(np.asarray(x[-1], dtype=float) for x in part.config))
        self.viewer.update(cfg, ghost=None if truth is None else truth.config)

    def _readouts_html(self, part, block, truth) -> str:
        r, l = part.ohms_filtered[-1], part.lengths[-1]
        tgt = np.full(self.n_tendons, np.nan) if self.target is None else self.target
        rows = "".join(
            f"<tr><td>{i + 1}</td><td>{r[i]:.3f}</td><td>{l[i] * 1e3:.1f}</td>"
            f"<td>{tgt[i] * 1e3:.1f}</td><td>{self.duties[i]:+.2f}</td>"
            + (f"<td>{truth.lengths[i] * 1e3:.1f}</td>" if truth is not None else "")
            + "</tr>"
            for i in range(self.n_tendons)
        )
        true_head = "<th>true l [mm]</th>" if truth is not None else ""
        L, phi, theta = (np.atleast_1d(x[-1]) for x in part.config)
        tip = part.tip[-1] * 1e3
        lines = [
            (f"module {k + 1}: " if self.n_modules > 1 else "")
            + f"θ = {np.degrees(theta[k]):.1f}°, φ = {np.degrees(phi[k]):.0f}°, "
            f"L = {L[k] * 1e3:.1f} mm (ΔL = {(L[k] - m.rest_length) * 1e3:+.1f} mm)"
            for k, m in enumerate(self.stack.modules)
        ]
        lines.append(f"tip = ({tip[0]:.1f}, {tip[1]:.1f}, {tip[2]:.1f}) mm")
        if truth is not None:
            err = np.linalg.norm(part.tip[-1] - truth.tip) * 1e3
            lines.append(f"tip error vs the plant's truth: {err:.1f} mm")
        stats = self.rig.stats
        lines.append(
            f"board time {block['t'][-1]:.1f} s · frames {stats['frames']} · "
            f"CRC errors {stats['crc_errors']} · dropped {stats['overruns']}"
        )
        return (
            '<table style="font-family:monospace;font-size:12px;border-spacing:10px 2px">'
            "<tr><th>tendon</th><th>R [Ω]</th><th>l [mm]</th><th>target [mm]</th>"
            f"<th>duty</th>{true_head}</tr>{rows}</table>"
            + "".join(f'<div style="font-family:monospace;font-size:12px">{x}</div>' for x in lines)
        )

    def history(self) -> dict[str, np.ndarray]:
        """The last ``plot_window`` seconds of ticks, one row per tick that read samples
        (:meth:`LiveLab.history <origami_lab.live_lab.LiveLab.history>`)."""
        return self.lab.history()

    def redraw_plot(self) -> None:
        """Send the live plot the whole window again (the browser redraws it)."""
        self._plot_server.plot_rows(_plot_rows(**self.lab.history()), clear=True)

    # ------------------------------------------------------------- the updater

    @property
    def updating(self) -> bool:
        """True while the background updater runs."""
        return self._thread is not None and self._thread.is_alive()

    def start_updates(self) -> None:
        """Start the one background thread that calls :meth:`step` ``refresh_hz`` times a second."""
        if self.updating:
            return
        self._halt = threading.Event()
        self._thread = threading.Thread(
            target=self._run, args=(self._halt,), name="LabPanel updater", daemon=True
        )
        self._thread.start()

    def stop_updates(self) -> None:
        """Stop the updater and wait for it to end."""
        self._halt.set()
        thread = self._thread
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout=5.0)
        self._thread = None

    def _run(self, halt: threading.Event) -> None:
        period = 1.0 / self.refresh_hz
        next_tick = time.monotonic()
        while not halt.is_set():
            try:
                self.step()
            except Exception as e:  # show it: a silent dead updater is worse
                self._say(f"The update loop stopped: {type(e).__name__}: {e}", "error")
                break
            if self.rig is None or not self.streaming:
                break
            next_tick = max(next_tick + period, time.monotonic())
            halt.wait(next_tick - time.monotonic())

    # ---------------------------------------------------------------- closing

    def close(self) -> None:
        """Disconnect, stop the viewer (or plot server) it started, close the widgets."""
        self.disconnect()
        if self._own_viewer and self.viewer is not None:
            self.viewer.close()
        if self._own_plot_server:
            self._plot_server.close()
        self._ui.close()
        _close_tree(self.widget)

    def __enter__(self) -> LabPanel:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        where = self.rig.port if self.rig is not None else "no rig"
        return f"<LabPanel {where}{', streaming' if self.streaming else ''}>"


def _close_tree(widget) -> None:
    for child in getattr(widget, "children", ()):
        _close_tree(child)
    widget.close()


def _plot_rows(t, lengths, target, true_lengths, tip, true_tip) -> np.ndarray:
    """History columns (:meth:`LiveLab.history`, (N,) and (N, k)), or one row of them
    ((), (k,)), as the live plot's rows (N, C) or row (C,): t [s], lengths, targets,
    truths, tip x, y, true tip x, y [mm] (see :func:`origami_lab.viewer.plot.plot_layout`)."""
    mm = np.concatenate([lengths, target, true_lengths, tip[..., :2], true_tip[..., :2]], axis=-1)
    return np.concatenate([np.asarray(t)[..., None], mm * 1e3], axis=-1)


class _KernelLoop:
    """Runs widget changes on the thread that built the panel: the kernel's event loop.

    Built in a cell, it keeps the loop that runs the cell (``asyncio.get_running_loop``)
    and a copy of the cell's context (where ipykernel keeps the message it answers). A
    change asked for from that thread happens at once; from another thread (the updater)
    it is handed to the loop with ``call_soon_threadsafe`` and the copied context, latest
    wins per key, so a kernel busy with a cell gets one change per key when it is free,
    not a queue. Outside a running loop (a script, the tests) changes happen at once.
    """

    def __init__(self) -> None:
        try:
            self.loop: asyncio.AbstractEventLoop | None = asyncio.get_running_loop()
        except RuntimeError:
            self.loop = None
        self.thread = threading.current_thread()
        self.context = contextvars.copy_context()
        self._pending: dict[str, object] = {}
        self._lock = threading.Lock()
        self._scheduled = False

    def set(self, key: str, change) -> None:
        """Make ``change()`` (which sets widget traits) happen on the loop's thread."""
        if self.loop is None or threading.current_thread() is self.thread:
            with self._lock:
                self._pending.pop(key, None)  # this one is newer
            change()
            return
        with self._lock:
            self._pending[key] = change
            if self._scheduled:
                return
            self._scheduled = True
        try:
            self.loop.call_soon_threadsafe(self._flush, context=self.context)
        except RuntimeError:  # the loop is closed: the kernel is going away
            with self._lock:
                self._pending.clear()
                self._scheduled = False

    def _flush(self) -> None:
        with self._lock:
            changes, self._pending = list(self._pending.values()), {}
            self._scheduled = False
        for change in changes:
            change()

    def close(self) -> None:
        """Drop changes not yet made (the widgets are closing)."""
        with self._lock:
            self._pending.clear()

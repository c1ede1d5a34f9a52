"""A stack of modules (issue 14) as a meshcat scene, and its live viewer.

:class:`StackScene` is :class:`~origami_lab.viewer.scene.ManipulatorScene` over the whole
stack (:class:`~origami_lab.geometry.StackGeometry`): the same static parts and the same
fixed order of moving nodes, numbered along the whole backbone of
:func:`~origami_lab.kinematics.stack_backbone` (Σ n_links units and rings, base first),
and in addition

* **plates** — one rigid plate between each two modules (``/origami/plates/k`` on top of
  module k), wider than the tube; drawn ``plate_thickness`` thick, or 2 mm when the
  geometry takes them as thin (0);
* **tendons** — every tendon of the stack, in its own colour (module 1's in the single
  module's red, green, blue), from the base through every module it passes to its own
  module's top (:func:`~origami_lab.kinematics.stack_tendon_paths`): Σ n_links segments
  each, the ones above a tendon's end folded to nothing at its end.

A frame is drawn from the stack's configurations, a ``Config`` whose fields have one
value per module (base first). Live, only those travel (a config frame of every module's
L, φ, θ): the page composes the modules as :meth:`StackScene.transforms` does
(``scene.js``, with :meth:`StackScene.page_layout`).
"""

from __future__ import annotations

import numpy as np

from origami_lab import kinematics
from origami_lab.geometry import StackGeometry
from origami_lab.viewer._meshcat import geometry as mg
from origami_lab.viewer.live import ManipulatorViewer
from origami_lab.viewer.scene import (
    ROOT,
    ManipulatorScene,
    ViewerStyle,
    _material,
    _set_object,
    camera_position,
    ghost_kind,
    link_transforms,
    prism_mesh,
    segment_transforms,
    translations,
)

STACK_TENDON_COLORS = (
    0xD62728, 0x2CA02C, 0x1F77B4,  # module 1: the single module's (plots.TENDON_COLOURS)
    0xFF7F0E, 0x9467BD, 0x17BECF,  # module 2
    0x8C564B, 0xE377C2, 0xBCBD22,  # module 3
)  # fmt: skip
"""Tendon colours of a stack, module by module (matplotlib's tab10)."""

PLATE_COLOR = 0x3C4450
"""The plates between modules: darker than the rings."""
PLATE_DRAWN_THICKNESS = 2e-3
"""[m] How thick a plate the geometry takes as thin (``plate_thickness`` 0) is drawn."""
PLATE_OVERHANG = 6e-3
"""[m] How far a plate reaches beyond the tube's outer surface (display only)."""
CAMERA_DISTANCE = 2.1
"""The camera sits this many rest heights of the stack from its middle (one module's
view: :data:`~origami_lab.viewer.scene.CAMERA_DISTANCE`, 2.3): a stack is taller than
it swings out."""


class StackScene(ManipulatorScene):
    """Static meshcat commands and per-frame transforms of a stack of modules.

    Parameters
    ----------
    stack : StackGeometry, optional
        The stack; default two of the paper's modules (``StackGeometry.uniform(2)``).
    pattern, unit_mesh, ring_height
        The unit drawn in every link of every module, as for
        :class:`~origami_lab.viewer.scene.ManipulatorScene`.
    style : ViewerStyle, optional
        Default: :class:`ViewerStyle` with :data:`STACK_TENDON_COLORS`.
    """

    def __init__(
        self,
        stack: StackGeometry | None = None,
        pattern=None,
        style: ViewerStyle | None = None,
        *,
        unit_mesh=None,
        ring_height: float | None = None,
    ) -> None:
        stack = StackGeometry.uniform(2) if stack is None else kinematics.as_stack(stack)
        style = ViewerStyle(tendon_colors=STACK_TENDON_COLORS) if style is None else style
        super().__init__(pattern, stack, style, unit_mesh=unit_mesh, ring_height=ring_height)
        plates = [f"{ROOT}/plates/{k}" for k in range(1, stack.n_modules)]
        self._slices["plates"] = slice(len(self.paths), len(self.paths) + len(plates))
        self.paths = (*self.paths, *plates)
        self.plate_radius = self.outer_radius + PLATE_OVERHANG
        """[m] Radius of the plates as drawn."""

    @property
    def stack(self) -> StackGeometry:
        """The stack drawn (also :attr:`geometry`)."""
        return self.geometry

    def _reach(self) -> float:
        return self.stack.rest_height

    def _base_holes(self) -> np.ndarray:
        beta = np.asarray(self.stack.tendon_angles)
        r = np.asarray(self.stack.tendon_radii)[:, None]
        return r * np.stack([np.cos(beta), np.sin(beta)], axis=-1)

    def _view_commands(self) -> list[dict]:
        # The single module's view, from the stack's own distance.
        cmds = super()._view_commands()
        camera = cmds[-1]
        assert camera["property"] == "position", camera  # the last: where the camera is
        camera["value"] = camera_position(CAMERA_DISTANCE * self._reach())
        return cmds

    def static_commands(self) -> list[dict]:
        """:meth:`ManipulatorScene.static_commands` and the plates between modules."""
        cmds = super().static_commands()
        thick = self.stack.plate_thickness or PLATE_DRAWN_THICKNESS
        plate = mg.TriangularMeshGeometry(*prism_mesh(48, self.plate_radius, thick))
        mat = _material(PLATE_COLOR)
        cmds += [_set_object(path, plate, mat) for path in self._group("plates")]
        return cmds

    def tip(self, cfg: kinematics.Config) -> np.ndarray:
        """The stack's tip (3,) [m], eq. (2) per module (:func:`stack_tip_position`)."""
        return kinematics.stack_tip_position(self._configs(cfg, "cfg"), self.stack)

    def transforms(self, cfg: kinematics.Config, ghost=None, trail=None) -> np.ndarray:
        """Transforms of every moving node, shape (len(paths), 4, 4), for one frame.

        Parameters
        ----------
        cfg : Config
            The stack's shape: fields of shape (n_modules,), base module first.
        ghost : Config of the stack, array (3,), or None
            A second shape (e.g. the plant's truth), a tip [m], or nothing.
        trail : array (k, 3), optional
            Past tip positions [m], newest first (:class:`TipTrail`).
        """
        stack = self.stack
        cfgs = self._configs(cfg, "cfg")
        m = np.zeros((len(self.paths), 4, 4))
        frames = kinematics.stack_backbone(cfgs, stack)
        tops = kinematics.stack_frames(cfgs, stack)
        plate = np.eye(4)
        plate[2, 3] = stack.plate_thickness
        units = []
        for k, module in enumerate(stack.modules):
            local = link_transforms(
                kinematics.Config(*(x[k] for x in cfgs)), module.n_links, self.pitch
            )
            units.append(local if k == 0 else tops[k] @ plate @ local)
        m[self._slices["units"]] = np.concatenate(units)
        m[self._slices["rings"]] = frames[1:]
        paths = kinematics.stack_tendon_paths(cfgs, stack)  # (N + 1, T, 3), NaN above the ends
        ends = np.cumsum([mod.n_links for mod in stack.modules])[list(stack.tendon_module)]
        paths = np.where(np.isnan(paths), paths[ends, np.arange(stack.n_tendons)], paths)
        seg = segment_transforms(paths[:-1], paths[1:])  # (N, T, 4, 4)
        m[self._slices["tendons"]] = seg.transpose(1, 0, 2, 3).reshape(-1, 4, 4)
        m[self._slices["plates"]] = tops[1:-1] @ self._plate_lift()
        tip = frames[-1, :3, 3]
        radius = self.style.tip_radius
        m[self._slices["tip"]] = translations(tip, radius)[None]
        m[self._slices["trail"]] = self._trail_transforms(tip, trail)
        m[self._slices["ghost_links"]] = np.eye(4)
        m[self._slices["ghost_rings"]] = np.eye(4)
        m[self._slices["ghost_tip"]] = translations(tip, 1.4 * radius)[None]
        kind = ghost_kind(ghost)
        if kind == "shape":
            gframes = kinematics.stack_backbone(self._configs(ghost, "ghost"), stack)
            origins = gframes[:, :3, 3]
            m[self._slices["ghost_links"]] = segment_transforms(origins[:-1], origins[1:])
            m[self._slices["ghost_rings"]] = gframes[1:]
            m[self._slices["ghost_tip"]] = translations(origins[-1], 1.4 * radius)[None]
        elif kind == "tip":
            m[self._slices["ghost_tip"]] = translations(np.asarray(ghost, float), 1.4 * radius)[
                None
            ]
        return m

    def frame(self, cfg: kinematics.Config, ghost=None) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`transforms` without the trail (its rows left at zero), and the tip (3,) [m]."""
        m = self.transforms(cfg, ghost)
        m[self._slices["trail"]] = 0.0
        return m, m[self._slices["tip"]][0, :3, 3].copy()

    def page_layout(self) -> dict:
        """:meth:`ManipulatorScene.page_layout` of the whole stack: each module's links,
        the plate between modules, the module each tendon ends on, and the plates' rows."""
        stack = self.stack
        return {
            **super().page_layout(),
            "modules": [m.n_links for m in stack.modules],
            "plate_thickness": stack.plate_thickness,
            "plate_lift": self._plate_lift()[2, 3],
            "tendon_module": list(stack.tendon_module),
        }

    def _plate_lift(self) -> np.ndarray:
        """Where a plate is drawn from its module's top: there, or a thin plate (0 in the
        geometry) drawn :data:`PLATE_DRAWN_THICKNESS` thick and straddling the joint."""
        lift = np.eye(4)
        if self.stack.plate_thickness == 0:
            lift[2, 3] = -PLATE_DRAWN_THICKNESS / 2
        return lift

    def check_config(self, cfg, what: str = "cfg") -> kinematics.Config:
        """``cfg`` checked: the stack's Config, fields of shape (n_modules,) (copies: a
        viewer draws them later, when asked)."""
        return kinematics.Config(*(np.array(x) for x in self._configs(cfg, what)))

    def _configs(self, cfg, what: str) -> kinematics.Config:
        n = self.stack.n_modules
        try:
            L, phi, theta = (np.asarray(x, dtype=float) for x in cfg)
            L, phi, theta = np.broadcast_arrays(L, phi, theta)
        except (TypeError, ValueError) as err:
            raise ValueError(f"{what} must be a Config of the stack's {n} modules") from err
        if L.shape != (n,) or not np.all(L > 0):
            raise ValueError(
                f"{what} must be a Config with fields of shape ({n},) (one per module) and "
                f"L > 0 m, got {cfg!r}"
            )
        return kinematics.Config(L, phi, theta)


class StackViewer(ManipulatorViewer):
    """A live meshcat view of a stack of modules, served on loopback.

    :class:`~origami_lab.viewer.ManipulatorViewer` drawing a :class:`StackScene`:
    ``update(cfgs)`` takes the stack's configurations (fields (n_modules,)),
    ``update_tendons(lengths)`` its tendon lengths (n_tendons,), solved base up.

    Parameters
    ----------
    stack : StackGeometry, optional
        Default two of the paper's modules.
    pattern, style, port, base_url
        As for :class:`~origami_lab.viewer.ManipulatorViewer`.
    """

    def __init__(
        self,
        stack: StackGeometry | None = None,
        *,
        pattern=None,
        style: ViewerStyle | None = None,
        port: int = 0,
        base_url: str | None = None,
    ) -> None:
        super().__init__(stack, pattern=pattern, style=style, port=port, base_url=base_url)

    def _make_scene(self, pattern, geometry, style, unit_mesh, ring_height) -> StackScene:
        return StackScene(geometry, pattern, style, unit_mesh=unit_mesh, ring_height=ring_height)

    def _rest_config(self) -> kinematics.Config:
        n = self.geometry.n_modules
        rest = np.array([m.rest_length for m in self.geometry.modules])
        return kinematics.Config(rest, np.zeros(n), np.zeros(n))

    def update_tendons(self, lengths, ghost=None) -> None:
        """Draw the shape of the stack's tendon lengths (n_tendons,) [m], base up
        (:func:`~origami_lab.kinematics.stack_tendons_to_configs`)."""
        self.update(kinematics.stack_tendons_to_configs(lengths, self.geometry), ghost)

    def __repr__(self) -> str:
        n = self.geometry.n_modules
        return f"<StackViewer of {n} modules at {self.url} ({self.n_clients} browser(s))>"


__all__ = ["STACK_TENDON_COLORS", "StackScene", "StackViewer"]

"""The truth as a declared side channel: what a simulated rig really did, for scoring.

A simulated port (``mock://``, ``sim://``) declares its plant as one
:class:`TruthSource`, its ``truth_source`` attribute; the driver hands it out as
:attr:`Rig.truth_source <origami_lab.rig.Rig.truth_source>` and :meth:`Rig.truth
<origami_lab.rig.Rig.truth>`. A board, ``webserial://`` and a recording declare none
(None). Nothing else reaches through the port: the estimator never reads the truth, the
scorers (ghosts, tracker simulators, error figures) read it only here.

Times are the board's clock, as the samples' ``t``: board time ``t`` is plant time
``t + boot_time``.
"""

from __future__ import annotations

import dataclasses
import threading
from collections.abc import Callable
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np

from origami_lab.kinematics import Config

if TYPE_CHECKING:  # scipy.spatial costs a kernel ~38 MB: imported when a rotation is asked
    from scipy.spatial.transform import Rotation


@dataclasses.dataclass(frozen=True)
class Truth:
    """What really happened in the plant, for scoring only.

    The points are those the plant's bounded history kept (see
    :class:`~origami_lab.rig.plant.Plant`): linear interpolation between them
    (``np.interp``) gives the lengths at any step within ``history_tolerance``; the tip
    and configuration are the body's at those points. The tip's orientation is worked out
    only when asked (:attr:`tip_rotation`): a live panel reads the truth 20 times a
    second and never needs it.
    """

    t: np.ndarray
    """Time [s], shape (N,): the plant's (:meth:`Plant.truth`) or the board's
    (:meth:`TruthSource.history`, :meth:`TruthSource.at`)."""
    lengths: np.ndarray
    """Tendon lengths [m], shape (N, n_tendons)."""
    config: Config
    """Configuration by eq. (3) of the lengths; a stack's has fields (N, n_modules), each
    module's (:func:`~origami_lab.kinematics.stack_tendons_to_configs`)."""
    tip: np.ndarray
    """True tip position [m] in the base frame, shape (N, 3) (not exactly PCC)."""
    rotation_of: Callable[[], Rotation] = dataclasses.field(repr=False, compare=False)
    """Works out :attr:`tip_rotation` (called once, when it is first read)."""

    @cached_property
    def tip_rotation(self) -> Rotation:
        """Orientation of the tip plate in the base frame, N rotations (one for a single
        instant)."""
        return self.rotation_of()

    def _replace(self, **fields) -> Truth:
        """A copy with ``fields`` changed (the rotation is the same instants')."""
        return dataclasses.replace(self, **fields)

    def __getstate__(self) -> dict:
        # rotation_of is a closure over the plant, which does not pickle: a pickled truth
        # (saved for grading, sent to a worker process) carries the rotation itself
        rotation = self.tip_rotation
        return {**self.__dict__, "rotation_of": _Known(rotation)}


class _Known:
    """A :attr:`Truth.rotation_of` for a rotation already worked out (an unpickled truth)."""

    def __init__(self, rotation: Rotation) -> None:
        self.rotation = rotation

    def __call__(self) -> Rotation:
        return self.rotation


class TruthSource:
    """A plant's truth on the board's clock (see the module docstring).

    Parameters
    ----------
    plant : origami_lab.rig.plant.Plant
        The physics twin; read only, under ``lock``.
    lock : threading.Lock, optional
        Held by whoever steps the plant (the mock's port, sim://'s plant link).
    boot_time : float
        Plant time [s] at which the board booted.
    """

    def __init__(self, plant, *, lock=None, boot_time: float = 0.0) -> None:
        self._plant = plant
        self._lock = lock if lock is not None else threading.Lock()
        self.boot_time = float(boot_time)
        self._last_shape: tuple | None = None  # (lengths' bytes, Config, tip): _now

    @property
    def geometry(self):
        """The body's :class:`~origami_lab.geometry.ManipulatorGeometry` (a
        :class:`~origami_lab.geometry.StackGeometry` for a stack)."""
        return self._plant.params.body.geometry

    @property
    def tendons(self):
        """The threads in use, one per tendon (:class:`~origami_lab.thread.Thread`)."""
        return self._plant.tendons

    def tip_of(self, lengths) -> tuple[Config, np.ndarray, Rotation]:
        """The body's true shape for tendon lengths (..., n) [m]: (Config, tip, rotation)."""
        return self._plant.tip_of(lengths)

    def history(self) -> Truth:
        """The plant's kept history up to now, on the board's clock."""
        with self._lock:
            h = self._plant.truth()
        return h._replace(t=h.t - self.boot_time)

    def at(self, t=None) -> Truth:
        """The state at board time(s) ``t`` [s] (interpolated in the kept history), or now.

        Fields have the shape of ``t`` in front: now, ``lengths`` (n,) and ``tip`` (3,).
        """
        if t is None:
            return self._now()
        tb = np.asarray(t, dtype=float)
        h = self.history()
        lengths = np.stack(
            [np.interp(tb, h.t, h.lengths[:, i]) for i in range(h.lengths.shape[1])], -1
        )
        flat = np.reshape(lengths, (-1, np.shape(lengths)[-1]))
        cfg, tip = self._plant.shape_of(flat)
        shape = tb.shape
        cfg = Config(*(np.reshape(x, (*shape, *np.shape(x)[1:])) for x in cfg))  # a stack's
        # configurations keep their module axis

        def rotation() -> Rotation:
            rot = self.tip_of(flat)[2]
            return rot if shape else rot[0]

        return Truth(tb if shape else float(tb), np.reshape(lengths, (*shape, -1)), cfg,
                     np.reshape(tip, (*shape, 3)), rotation)  # fmt: skip

    def _now(self) -> Truth:
        """:meth:`at` now. The shape of the last lengths seen is kept and copies of it
        handed out while they have not changed: a tube at rest, whose truth a live panel
        reads 20 times a second, is worked out once."""
        with self._lock:
            lengths, now = self._plant.lengths, self._plant.t
        key = lengths.tobytes()
        last = self._last_shape
        if last is None or last[0] != key:
            cfg, tip = self._plant.shape_of(lengths[None])
            cfg = Config(*(np.reshape(x, np.shape(x)[1:]) for x in cfg))  # a stack's: (m,)
            last = self._last_shape = (key, cfg, tip[0])
        _, cfg, tip = last

        def rotation() -> Rotation:
            return self.tip_of(lengths[None])[2][0]

        return Truth(now - self.boot_time, lengths, Config(*(x.copy() for x in cfg)),
                     tip.copy(), rotation)  # fmt: skip


def as_truth_source(x) -> TruthSource:
    """``x`` as a :class:`TruthSource`: one already, a Rig's, or a bare plant's (boot 0)."""
    if isinstance(x, TruthSource):
        return x
    source = getattr(x, "truth_source", None)
    if isinstance(source, TruthSource):
        return source
    if hasattr(x, "truth") and hasattr(x, "tip_of") and hasattr(x, "params"):
        return TruthSource(x)
    raise TypeError(
        f"expected a TruthSource (rig.truth_source), a simulated Rig or a Plant, got "
        f"{type(x).__name__}: a board, webserial:// and replay:// carry no truth"
    )


__all__ = ["Truth", "TruthSource", "as_truth_source"]

"""Simulated trackers that watch a rig's truth: motion capture (OptiTrack Motive) and
video (Tracker), the paper's two references (Sec. III).

Both take a :class:`~origami_lab.rig.truth.TruthSource` (``rig.truth_source`` of a
``mock://`` or ``sim://`` rig; a bare :class:`~origami_lab.rig.plant.Plant` is taken as
one with its board booted at plant time 0) and never touch the port.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from origami_lab import kinematics, mocap
from origami_lab.geometry import StackGeometry
from origami_lab.rig.truth import TruthSource, as_truth_source

if TYPE_CHECKING:  # scipy.spatial costs a kernel ~38 MB: imported where a tracker runs
    from scipy.spatial.transform import Rotation


@dataclass(frozen=True)
class MocapParams:
    """An OptiTrack-like tracker of a rigid body on the tip plate.

    Parameters
    ----------
    rate_hz : float
        Frame rate [Hz]. Assumption: 120 Hz, Motive's common default.
    yaw : float
        Unknown turn of the rig about the vertical [rad]. Assumption: 25°.
    offset : (float, float, float)
        Where the rig's base sits in the tracker frame [m] (x, y, z with y up).
        Assumption: on a table 0.75 m high, off the tracker origin.
    time_offset : float
        Tracker clock minus rig clock [s]: the take starts this much before the rig's
        t = 0. Assumption: 0.35 s (takes are started by hand).
    noise : float
        Position noise per axis [m rms]. Assumption: 0.2 mm (sub-millimetre, as OptiTrack
        rates its rigid bodies).
    occlusion_rate : float
        Occlusion gaps per second [1/s]; each lasts an exponential time with mean
        ``occlusion_mean`` [s]. Assumption: 0.2 /s and 0.15 s.
    """

    rate_hz: float = 120.0
    yaw: float = np.radians(25.0)
    offset: tuple[float, float, float] = (0.42, 0.75, -0.18)
    time_offset: float = 0.35
    noise: float = 0.2e-3
    occlusion_rate: float = 0.2
    occlusion_mean: float = 0.15

    def to_mocap(self) -> Rotation:
        """Rotation from the rig's base frame (z up) to the tracker frame (y up)."""
        from scipy.spatial.transform import Rotation

        z_up_to_y_up = Rotation.from_matrix([[1, 0, 0], [0, 0, 1], [0, -1, 0]])
        return Rotation.from_rotvec([0.0, self.yaw, 0.0]) * z_up_to_y_up


class MocapTracker:
    """Watches the plant's tip as a motion-capture system would.

    Parameters
    ----------
    params : MocapParams
    seed : int
        Seeds noise and occlusions (independent of the plant's own draws).
    """

    def __init__(self, params: MocapParams | None = None, seed: int = 0) -> None:
        self.params = MocapParams() if params is None else params
        self.rng = np.random.default_rng([seed, 0x6D6F636170])

    def observe(self, truth: TruthSource, name: str = "tip") -> mocap.MotiveTake:
        """A take of the tip over the truth's kept history, as Motive would export it.

        ``truth`` is ``rig.truth_source`` (or a plant).

        The rigid body ``name`` carries the tip plate's pose in the tracker's Y-up frame;
        a second one, ``base``, sits on the base plate with its pivot at the centre of the
        tube's base and its axes along the rig's (as one sets a rigid body's pivot in
        Motive), so :func:`origami_lab.mocap.compare_with_take` can put the take into the
        rig's frame without fitting it to the estimate.
        :func:`origami_lab.mocap.write_motive_csv` writes it as a CSV take.

        Frames are at the tracker's rate on its own clock: frame k is at rig (board) time
        ``k / rate - time_offset`` after the history's start; before the rig's first
        instant the tube rests as then. The take spans the plant's kept history (all of
        it unless more than ``plant.history_points`` points were needed, see
        :class:`~origami_lab.rig.plant.Plant`).
        """
        p = self.params
        source = as_truth_source(truth)
        truth = source.history()
        t_rig0, t_rig1 = truth.t[0], truth.t[-1]
        n = int(np.floor((t_rig1 - t_rig0 + p.time_offset) * p.rate_hz)) + 1
        time = np.arange(n) / p.rate_hz
        t_rig = np.clip(time - p.time_offset + t_rig0, t_rig0, t_rig1)
        lengths = np.stack([np.interp(t_rig, truth.t, col) for col in truth.lengths.T], -1)
        _, tip, rot = source.tip_of(lengths)
        to_m = p.to_mocap()
        pos = to_m.apply(tip) + np.asarray(p.offset)
        pos = pos + p.noise * self.rng.standard_normal(pos.shape)
        quat = (to_m * rot).as_quat()  # x, y, z, w
        hidden = self._occlusions(time)
        pos[hidden] = np.nan
        quat[hidden] = np.nan
        error = np.where(hidden, np.nan, p.noise)  # Motive's "Mean Marker Error" [m]
        body_take = mocap.RigidBody(position=pos, rotation=quat, mean_marker_error=error)
        # The base plate never moves and is never hidden; its markers are as noisy.
        base_pos = np.asarray(p.offset) + p.noise * self.rng.standard_normal((n, 3))
        base_quat = np.tile(to_m.as_quat(), (n, 1))
        base_take = mocap.RigidBody(position=base_pos, rotation=base_quat,
                                    mean_marker_error=np.full(n, p.noise))  # fmt: skip
        meta = {"Take Name": "origami_lab mock", "Length Units": "Meters"}
        return mocap.MotiveTake(
            time=time,
            frame=np.arange(n),
            frame_rate=p.rate_hz,
            rigid_bodies={name: body_take, "base": base_take},
            meta=meta,
        )

    def _occlusions(self, time: np.ndarray) -> np.ndarray:
        p = self.params
        hidden = np.zeros(time.shape, dtype=bool)
        if p.occlusion_rate <= 0 or time.size == 0:
            return hidden
        span = time[-1] + 1.0 / p.rate_hz
        n = self.rng.poisson(p.occlusion_rate * span)
        starts = self.rng.uniform(0.0, span, n)
        ends = starts + self.rng.exponential(p.occlusion_mean, n)
        for a, b in zip(starts, ends, strict=True):
            hidden |= (time >= a) & (time < b)
        return hidden


# ------------------------------------------------------------------------------ video


@dataclass(frozen=True)
class VideoParams:
    """A camera and Tracker following markers along one tendon's edge (Sec. III-B).

    The paper filmed markers placed along the manipulator near the tendons and measured
    the distances between them in Tracker. Here the markers sit where the tendon passes
    each ring (the backbone frames), and the camera looks square-on at the plane in which
    that tendon bends the tube, so the picture keeps the edge's true length.

    Parameters
    ----------
    rate_hz : float
        Video frame rate [Hz]. Assumption: 30 fps.
    noise : float
        Tracking noise per image coordinate [m rms]. Assumption: 0.3 mm, about a
        pixel of a 1080p frame that spans 0.3 m.
    time_offset : float
        Video clock minus board clock [s]. Assumption: 0 (the two started together);
        ``experiments.fit_tendon_map(max_lag=…)`` can find a non-zero one.
    """

    rate_hz: float = 30.0
    noise: float = 0.3e-3
    time_offset: float = 0.0


class VideoTracker:
    """Films the tendon edges as the paper's calibration video did."""

    def __init__(self, params: VideoParams | None = None, seed: int = 0) -> None:
        self.params = VideoParams() if params is None else params
        self.rng = np.random.default_rng([seed, 0x766964656F])

    def observe(self, truth: TruthSource, tendon: int, boot_time: float | None = None):
        """Marker tracks along ``tendon``'s edge over the truth's (kept) history.

        Parameters
        ----------
        truth : TruthSource
            ``rig.truth_source`` (or a plant, whose board booted at ``boot_time``).
        tendon : int
            1 … n_tendons.
        boot_time : float, optional
            With a bare plant: plant time at which the board booted, so the video's
            times are on the board's clock (plus ``time_offset``). A TruthSource
            knows its own.

        Returns
        -------
        (t, tracks)
            Frame times [s] and ``{"marker k": {"x": (N,), "y": (N,)}}`` [m] in the
            image plane (x along the bending direction, y up), ready for
            :func:`origami_lab.mocap.write_tracker`.
        """
        source = as_truth_source(truth)
        if boot_time is not None:
            source = TruthSource(source._plant, lock=source._lock, boot_time=boot_time)
        g = source.geometry
        if tendon not in range(1, g.n_tendons + 1):
            which = ", ".join(map(str, range(1, g.n_tendons))) + f" or {g.n_tendons}"
            raise ValueError(f"tendon must be {which}, got {tendon!r}")
        p = self.params
        truth = source.history()
        t = np.arange(truth.t[0], truth.t[-1], 1.0 / p.rate_hz)
        lengths = np.stack([np.interp(t, truth.t, col) for col in truth.lengths.T], -1)
        if isinstance(g, StackGeometry):  # markers up the stack to the tendon's own module top
            cfg = kinematics.stack_tendons_to_configs(lengths, g)
            points = kinematics.stack_tendon_paths(cfg, g)[:, :, tendon - 1, :]
            points = points[:, np.isfinite(points[0, :, 0])]
        else:
            cfg = kinematics.tendons_to_config(lengths, g)
            points = kinematics.tendon_paths(cfg, g)[:, :, tendon - 1, :]  # (N, n+1, xyz)
        beta = g.tendon_angles[tendon - 1]
        u = points[..., 0] * np.cos(beta) + points[..., 1] * np.sin(beta)
        v = points[..., 2]
        u = u + p.noise * self.rng.standard_normal(u.shape)
        v = v + p.noise * self.rng.standard_normal(v.shape)
        tracks = {f"marker {k + 1}": {"x": u[:, k], "y": v[:, k]} for k in range(u.shape[1])}
        return t + p.time_offset, tracks

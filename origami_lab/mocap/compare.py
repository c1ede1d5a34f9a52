"""Scoring and its figures: :func:`path_errors`, :func:`compare_with_take`, and the plots.

A Motive take is aligned (:func:`~origami_lab.mocap.align.align_time`), put in the kit's
base frame (:func:`frame_from_body` or :func:`~origami_lab.mocap.align.register`) and
scored against a reconstructed tip path.

The plots, each returning its matplotlib Figure (:mod:`origami_lab.plots`):
:func:`plot_paths` (paths in 3D or on a plane), :func:`plot_tracked_length` (Fig. 5A: one
tendon's length from resistance against the video's) and :func:`plot_path_vs_take`
(Fig. 5B: the run and the tip path against motion capture).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from origami_lab.mocap.align import Registration, align_time, register
from origami_lab.mocap.motive import MotiveTake, RigidBody

# --------------------------------------------------------------------------- error metrics


@dataclass(frozen=True, eq=False)
class PathErrors:
    """Distances between an estimated path and the truth, over the rows both have.

    Attributes
    ----------
    rmse : float
        √(mean ‖e‖²) [m].
    max : float
        Largest ‖e‖ [m].
    rmse_axis : ndarray
        √(mean e_j²) per axis [m], shape (k,).
    n_valid : int
        Rows used (no NaN in either path).
    """

    rmse: float
    max: float
    rmse_axis: np.ndarray
    n_valid: int

    def as_dict(self) -> dict:
        """Plain numbers for a JSON report [m]."""
        return {
            "rmse_m": self.rmse,
            "max_m": self.max,
            "rmse_axis_m": [float(v) for v in self.rmse_axis],
            "n_valid": self.n_valid,
        }

    def __str__(self) -> str:
        axes = ", ".join(f"{v * 1e3:.2f}" for v in self.rmse_axis)
        return (
            f"RMSE {self.rmse * 1e3:.2f} mm, max {self.max * 1e3:.2f} mm, "
            f"per axis ({axes}) mm over {self.n_valid} samples"
        )


def path_errors(estimate, truth) -> PathErrors:
    """RMSE, max and per-axis RMSE of ``estimate − truth`` [m], ignoring rows with NaN.

    Parameters
    ----------
    estimate, truth : array_like
        Paths on the same clock and in the same frame [m], shape (N, k).

    Raises
    ------
    ValueError
        Shapes differ or no row is valid in both.
    """
    e = np.asarray(estimate, dtype=float)
    r = np.asarray(truth, dtype=float)
    if e.shape != r.shape or e.ndim != 2:
        raise ValueError(f"estimate and truth must both be (N, k), got {e.shape} and {r.shape}")
    ok = np.isfinite(e).all(1) & np.isfinite(r).all(1)
    if not ok.any():
        raise ValueError("no sample is valid (free of NaN) in both paths")
    d = e[ok] - r[ok]
    norm = np.linalg.norm(d, axis=1)
    return PathErrors(
        rmse=float(np.sqrt(np.mean(norm**2))),
        max=float(norm.max()),
        rmse_axis=np.sqrt(np.mean(d**2, axis=0)),
        n_valid=int(ok.sum()),
    )


# --------------------------------------------------------------------------- plots

_STYLES = ({"ls": "-", "lw": 2.0}, {"ls": "--", "lw": 1.5}, {"ls": ":", "lw": 1.5})


def plot_paths(paths: Mapping[str, np.ndarray], *, ax=None, plane: str | None = None):
    """Draw paths [m] in mm: in 3D, or projected on ``plane`` ("xy", "xz", "yz").

    Parameters
    ----------
    paths : dict of str to ndarray
        Label → points (N, 3) [m]; NaN rows leave gaps.
    ax : matplotlib Axes, optional
        3D axes when ``plane`` is None; a new figure when not given.
    plane : str, optional

    Returns
    -------
    matplotlib Figure
        The figure of ``ax`` (the kit's convention, :mod:`origami_lab.plots`).
    """
    import matplotlib.pyplot as plt

    if plane is not None and (len(plane) != 2 or set(plane) - set("xyz")):
        raise ValueError(f"plane must be two of x, y, z such as 'xy', got {plane!r}")
    if ax is None:
        fig = plt.figure()
        ax = fig.add_subplot(projection="3d" if plane is None else None)
    for i, (label, points) in enumerate(paths.items()):
        mm = np.asarray(points, dtype=float) * 1e3
        if mm.ndim != 2 or mm.shape[1] != 3:
            raise ValueError(f"path {label!r} must be (N, 3), got {mm.shape}")
        cols = [0, 1, 2] if plane is None else ["xyz".index(c) for c in plane]
        ax.plot(*(mm[:, c] for c in cols), label=label, **_STYLES[i % len(_STYLES)])
    names = "xyz" if plane is None else plane
    ax.set_xlabel(f"{names[0]} [mm]")
    ax.set_ylabel(f"{names[1]} [mm]")
    if plane is None:
        ax.set_zlabel(f"{names[2]} [mm]")
    else:
        ax.set_aspect("equal", adjustable="datalim")
    ax.legend()
    return ax.figure


def plot_tracked_length(traj, tendon: int, t_tracked, l_tracked, *, t0: float = 0.0, fig=None):
    """Fig. 5A: one tendon's resistance, and its length from resistance against the video's.

    Parameters
    ----------
    traj : Trajectory
        The reconstruction (:func:`origami_lab.reconstruction.reconstruct`).
    tendon : int
        1 … n.
    t_tracked, l_tracked : (M,) arrays
        The video's times [s] (the board's clock) and tracked lengths [m]
        (:func:`origami_lab.experiments.tracked_lengths`).
    t0 : float
        Board time [s] shown as 0 (the start of the protocol).
    fig : matplotlib Figure or SubFigure, optional
        Where to draw two panels side by side; a new 11 × 3.8 in figure by default.

    Returns
    -------
    matplotlib Figure
    """
    import matplotlib.pyplot as plt

    from origami_lab.plots import tendon_colour

    i = _tendon_index(tendon, traj.lengths.shape[-1])
    fig = fig or plt.figure(figsize=(11, 3.8), layout="constrained")
    ax_r, ax_l = fig.subplots(1, 2)
    t, colour, k = traj.t - t0, tendon_colour(i), i + 1
    ax_r.plot(t, traj.ohms[:, i], color=colour, lw=0.5, alpha=0.4, label="raw")
    ax_r.plot(t, traj.ohms_filtered[:, i], color=colour, label="filtered")
    ax_r.set(xlabel="time [s]", ylabel=f"R{k} [Ω]", title=f"measured resistance, tendon {k}")
    ax_r.legend()
    # the two curves nearly coincide: the reference wide and pale, the estimate on top of it
    t_ref = np.asarray(t_tracked, dtype=float) - t0
    ax_l.plot(t_ref, np.asarray(l_tracked) * 1e3, color="0.6", lw=3.5, label="tracked (video)")
    ax_l.plot(
        t,
        traj.lengths[:, i] * 1e3,
        color=colour,
        ls=(0, (4, 2)),
        lw=1.2,
        label="reconstructed (resistance)",
    )
    ax_l.set(
        xlabel="time [s]",
        ylabel=f"l{k} [mm]",
        title="tracked vs reconstructed length",
        xlim=(t[0], t[-1]),
    )
    ax_l.legend()
    return fig


def plot_path_vs_take(
    traj, comparison: Comparison, *, motors=None, targets=None, t0: float = 0.0, fig=None
):
    """Fig. 5B: the run over time (left) and the tip path against motion capture (right).

    Left, one row each: the motor duties (with ``motors``), the filtered resistances, the
    reconstructed lengths (``targets`` dashed). Right: the top view of the reconstructed
    tip path and of the registered take, over the reconstruction's time.

    Parameters
    ----------
    traj : Trajectory
        The reconstruction.
    comparison : Comparison
        :func:`compare_with_take` of ``traj.t``, ``traj.tip`` and the take.
    motors : (N, n) array, optional
        Duties at ``traj.t`` (the samples' ``"motors"``).
    targets : (N, n) array, optional
        Target lengths [m] at ``traj.t`` (``experiments.Run.targets``).
    t0 : float
        Board time [s] shown as 0 (the start of the protocol).
    fig : matplotlib Figure or SubFigure, optional
        Where to draw; a new 11 × 6.5 in figure by default.

    Returns
    -------
    matplotlib Figure
    """
    import matplotlib.pyplot as plt

    from origami_lab.plots import tendon_colour

    fig = fig or plt.figure(figsize=(11, 6.5), layout="constrained")
    rows = 3 if motors is not None else 2
    grid = fig.add_gridspec(rows, 2)
    left = [fig.add_subplot(grid[k, 0]) for k in range(rows)]
    ax_p = fig.add_subplot(grid[:, 1])
    ax_r, ax_l = left[-2:]
    t = traj.t - t0
    for i in range(traj.lengths.shape[-1]):
        colour = tendon_colour(i)
        if motors is not None:
            left[0].plot(t, np.asarray(motors)[:, i], color=colour, lw=0.8)
        ax_r.plot(t, traj.ohms_filtered[:, i], color=colour)
        if targets is not None:
            ax_l.plot(t, np.asarray(targets)[:, i] * 1e3, color=colour, lw=0.8, ls="--")
        ax_l.plot(t, traj.lengths[:, i] * 1e3, color=colour, label=f"tendon {i + 1}")
    if motors is not None:
        left[0].set(ylabel="motor duty", title="controller duty (the loop closes on the estimate)")
    ax_r.set(ylabel="R [Ω]", title="resistance")
    dashed = " (dashed: target)" if targets is not None else ""
    ax_l.set(xlabel="time [s]", ylabel="l [mm]", title=f"reconstructed lengths{dashed}")
    during = (comparison.t >= traj.t[0]) & (comparison.t <= traj.t[-1])
    ax_p.plot(
        *(comparison.path[during, :2].T * 1e3),
        color="tab:orange",
        lw=0.8,
        label="motion capture (registered)",
    )
    ax_p.plot(*(traj.tip[:, :2].T * 1e3), "k", lw=1.2, label="proprioception")
    ax_p.set(xlabel="x [mm]", ylabel="y [mm]", aspect="equal", title="end-effector path, top view")
    # one legend under both columns: inside, it would cover a curve or the path
    handles = [*ax_l.get_legend_handles_labels()[0], *ax_p.get_legend_handles_labels()[0]]
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), fontsize=9)
    return fig


def _tendon_index(tendon: int, n: int) -> int:
    if tendon not in range(1, n + 1):
        raise ValueError(f"tendon must be 1 … {n}, got {tendon!r}")
    return int(tendon) - 1


# ------------------------------------------------------------------------ comparison


@dataclass(frozen=True)
class Comparison:
    """A motion-capture take set beside a reconstructed tip path.

    Attributes
    ----------
    lag : float
        Take clock minus the estimate's clock [s], found by cross-correlation.
    registration : Registration
        Maps the take's (Y-up) frame onto the estimate's base frame.
    errors : PathErrors
        Estimate against the registered take, where the take saw the body.
    t : (M,) array
        The take's frame times on the estimate's clock [s].
    path : (M, 3) array
        The take's positions in the base frame [m] (NaN where occluded).
    """

    lag: float
    registration: Registration
    errors: PathErrors
    t: np.ndarray
    path: np.ndarray


def frame_from_body(body: RigidBody) -> Registration:
    """The transform from the tracker's frame into a rigid body's own frame.

    With a rigid body on the rig's base plate, its pivot set in Motive at the centre of
    the tube's base and its axes along the rig's x, y and up, this maps the take into
    the kit's base frame without fitting anything to the estimate. The pose is averaged
    over the frames where the body was seen.
    """
    seen = np.isfinite(body.position).all(axis=1) & np.isfinite(body.rotation).all(axis=1)
    if not seen.any():
        raise ValueError("the base rigid body is never seen in the take")
    from scipy.spatial.transform import Rotation  # here: a live kernel need not import it

    pose = Rotation.from_quat(body.rotation[seen]).mean()  # body frame → tracker frame
    origin = body.position[seen].mean(axis=0)
    inverse = pose.inv().as_matrix()
    return Registration(inverse, -inverse @ origin, n_used=int(seen.sum()))


def compare_with_take(
    t,
    tip,
    take: MotiveTake,
    *,
    body: str | None = None,
    base: str | None = "base",
    max_lag: float = 2.0,
) -> Comparison:
    """Align, register and score a Motive take against a reconstructed tip path.

    1. The clocks are aligned on the vertical coordinate, the one axis both frames share
       whatever the rig's pose: the estimate's z against the take's Y (up).
    2. The take is put into the base frame. With a ``base`` rigid body in the take, its
       pose does it (:func:`frame_from_body`): nothing is fitted to the estimate, so
       every error of the estimate shows, a turned bending direction included. Without
       one, the take is registered onto the estimate (:func:`register`, Kabsch); that
       absorbs any error that is a rigid motion of the whole path, so the score is then
       optimistic (``Comparison.registration.rms`` says so).
    3. :func:`path_errors` scores the estimate, interpolated at the take's frames.

    Parameters
    ----------
    t : (N,) times of the estimate [s]
    tip : (N, 3) estimated tip [m] in the base frame (z up)
    take : MotiveTake
    body : str, optional
        The tip's rigid body; the first one that is not ``base`` by default.
    base : str or None
        Name of the base plate's rigid body; ``None`` (or absent) to fit the frame.
    max_lag : float
        Largest clock offset searched [s].
    """
    t = np.asarray(t, dtype=float)
    tip = np.asarray(tip, dtype=float)
    tips = [name for name in take.rigid_bodies if name != base]
    if not tips:
        raise ValueError("the take has no rigid body on the tip to compare with")
    name = tips[0] if body is None else body
    if name not in take.rigid_bodies:
        raise ValueError(f"no rigid body {name!r} in the take; it has {list(take.rigid_bodies)}")
    position = take.rigid_bodies[name].position
    lag = align_time(t, tip[:, 2], take.time, position[:, 1], max_lag)
    t_take = take.time - lag
    seen = np.isfinite(position).all(axis=1)
    during = seen & (t_take >= t[0]) & (t_take <= t[-1])
    estimate = np.stack([np.interp(t_take[during], t, tip[:, k]) for k in range(3)], -1)
    if base is not None and base in take.rigid_bodies:
        fit = frame_from_body(take.rigid_bodies[base])
    else:
        fit = register(position[during], estimate)
    path = np.full(position.shape, np.nan)
    path[seen] = fit.apply(position[seen])
    return Comparison(float(lag), fit, path_errors(estimate, path[during]), t_take, path)

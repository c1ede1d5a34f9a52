r"""Motion capture: read the reference, put it on the kit's clock and frame, score the path.

The paper checks its reconstructed end-effector path against an OptiTrack motion-capture
system (Sec. III-C, Fig. 5B) and calibrates the tendons against 10 markers followed in the
Tracker video-analysis software (Sec. III-B). This module reads both kinds of file and does
the three steps a comparison needs:

1. **Files.** :func:`read_motive_csv` / :func:`write_motive_csv` for OptiTrack Motive CSV
   exports (format 1.21, and 1.23 and later), :func:`read_tracker` for Tracker (Open Source Physics)
   data exports. Motive lengths come out in metres (converted from the file's Length
   Units); a Tracker export does not say its units, so :func:`read_tracker` returns
   Tracker's own units, as set in Tracker (usually m and s): convert them yourself.
2. **Time.** :func:`align_time`: the two recordings start at different moments; the delay
   is the peak of their normalized cross-correlation, refined below one sample by a
   parabola through the peak and its two neighbours.
3. **Frame.** :func:`register`: the rigid motion (and optionally the scale) that best maps
   one point set onto the other in the least-squares sense (Kabsch / Umeyama)::

       min over R, t, s of  Σ_i ‖ s R p_i + t − q_i ‖²

   Motive's frame is Y-up; the kit's base frame is Z-up. :data:`Y_UP_TO_Z_UP` turns one
   into the other; the remaining yaw and offset are what :func:`register` finds.

Then :func:`compare_with_take` does all three against a reconstructed tip path and
:func:`path_errors` scores it (RMSE, max, per axis). The figures, each returning its
matplotlib Figure: :func:`plot_paths` (mm on the axes), :func:`plot_tracked_length`
(Fig. 5A) and :func:`plot_path_vs_take` (Fig. 5B).

Motive CSV layout (as read and as written)
------------------------------------------
One key/value row (``Format Version,1.23,Take Name,…,Length Units,Millimeters,…``),
optionally a blank row, then header rows found by their first cells: ``,Type,…``,
``,Name,…``, ``,ID,…``, ``,Parent,…`` (format 1.24 and later), ``,,Rotation,…`` (the
quantity of each column), and ``Frame,Time (Seconds),X,Y,Z,W,…`` (its axis). Format 1.21
(read, not written) has the same rows without the labels: four rows starting ``,,``
(type, name, ID, quantity, in that order), and ``Frame,Time,…``. One data row per frame;
an occluded marker or an untracked rigid body leaves its cells blank (NaN here).
A rigid body has Rotation X, Y, Z, W (a quaternion, scalar last as in
:class:`scipy.spatial.transform.Rotation`), Position X, Y, Z and, with quality statistics
on, a Mean Marker Error column. Its Rigid Body Marker columns (named ``Body:Marker1``…)
are the expected marker positions, each optionally followed by a Marker Quality column;
Marker columns are markers as reconstructed.

Modules
-------
- :mod:`~origami_lab.mocap.motive`: OptiTrack Motive CSV read and write, the take's data objects.
- :mod:`~origami_lab.mocap.tracker`: Tracker data exports, read and write.
- :mod:`~origami_lab.mocap.align`: time alignment and Kabsch / Umeyama registration.
- :mod:`~origami_lab.mocap.compare`: error metrics, take-against-estimate comparison, and
  the figures of both (paths, Fig. 5A, Fig. 5B).

Every name below is importable from ``origami_lab.mocap`` itself.
"""

from origami_lab.mocap.align import Y_UP_TO_Z_UP, Registration, align_time, register, y_up_to_z_up
from origami_lab.mocap.compare import (
    Comparison,
    PathErrors,
    compare_with_take,
    frame_from_body,
    path_errors,
    plot_path_vs_take,
    plot_paths,
    plot_tracked_length,
)
from origami_lab.mocap.motive import (
    LENGTH_UNITS,
    MocapFileError,
    MotiveTake,
    RigidBody,
    read_motive_csv,
    write_motive_csv,
)
from origami_lab.mocap.tracker import read_tracker, write_tracker

__all__ = [
    "LENGTH_UNITS",
    "Y_UP_TO_Z_UP",
    "Comparison",
    "MocapFileError",
    "MotiveTake",
    "PathErrors",
    "Registration",
    "RigidBody",
    "align_time",
    "compare_with_take",
    "frame_from_body",
    "path_errors",
    "plot_path_vs_take",
    "plot_paths",
    "plot_tracked_length",
    "read_motive_csv",
    "read_tracker",
    "register",
    "write_motive_csv",
    "write_tracker",
    "y_up_to_z_up",
]

"""origami_lab: a browser-only teaching lab kit for the proprioceptive origami manipulator.

The kit follows Parvaresh et al., *Proprioceptive Origami Manipulator*: a Yoshimura PET
tube bent and shortened by conductive-thread tendons (three in the paper; how many and
where is the geometry's, :mod:`origami_lab.geometry`) whose resistance, read through
Wheatstone bridges, tells their length; piecewise-constant-curvature (PCC) kinematics
turns the lengths into the shape and the tip position.

Modules are named after the lab step they serve, in the notebooks' order::

    from origami_lab import fabrication   # 01: the crease pattern, laser files (a package)
    from origami_lab import bridge        # 02: the sensing circuit
    from origami_lab import thread, calibration, filters   # 03: resistance → length
    from origami_lab import kinematics    # 04: tendons ↔ configuration → tip
    from origami_lab import reconstruction, experiments, mocap  # 05: the path vs mocap
    from origami_lab import live_lab, widgets, viewer           # 06: the live lab
    from origami_lab import rig           # every step's rig, behind one URL (a package)

and beside them :mod:`~origami_lab.geometry` (the dimensions all share),
:mod:`~origami_lab.schedules` (the paper's protocols), :mod:`~origami_lab.plots` (the
drawings, and the convention that every plot returns its Figure),
:mod:`~origami_lab.exercises` (the notebooks' checks), :mod:`~origami_lab.demo` and
:mod:`~origami_lab.cli` (the ``origami-lab`` command), :mod:`~origami_lab.flash` and
:mod:`~origami_lab.stk500` (the firmware onto the board).
"""

__version__ = "0.1.0"

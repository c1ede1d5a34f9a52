"""The conductive thread: resistance of a tendon from its active length, and back.

A stainless-steel thread is a resistor whose value grows with the length of thread
between its contacts (Sec. II-C of Parvaresh et al.)::

    R = ρ l / A + R_lead

``ρ l / A`` is the paper's law for the *active* (sensed) length ``l``; ``R_lead`` is
everything in series that does not change when the tendon moves. The paper never names
it, but it needs it: its free thread reads 3.7281 Ω for 18 cm (Sec. III-B, about
20.7 Ω/m), while the rig's tendons read 9.5–10.5 Ω (Sec. III-B, bending up to 30°). At
20.7 Ω/m a 10 Ω tendon would be half a metre of active thread, three times the tube.
So the kit assumes that most of a rig tendon's resistance is fixed: leads, clips and
solder joints, and thread that carries current but is not part of the active length
(the run from the top plate back through the motor box to the bridge, turns on the
pulley). Whatever its origin, it only adds a constant, which is ``lead_ohm``.

All lengths are in metres, resistances in ohms.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from origami_lab.geometry import ManipulatorGeometry

#: Length [m] and resistance [Ω] of the paper's free-thread sample (Sec. III-B:
#: an 18 cm thread measured with an LCR meter; 3.7281 ± 0.0039 Ω under cyclic load).
#: Assumption: the loaded sample of Fig. 4B is the 18 cm thread of Fig. 4A (the paper
#: gives no gauge length for the force test).
PAPER_SAMPLE_LENGTH = 0.18
PAPER_SAMPLE_OHM = 3.7281
PAPER_SAMPLE_OHM_STD = 0.0039

#: Resistance per metre of the paper's thread [Ω/m], from the 18 cm sample.
PAPER_OHM_PER_M = PAPER_SAMPLE_OHM / PAPER_SAMPLE_LENGTH

#: Thread diameter [m] (Sec. II-B: three-ply stainless steel, 0.5 mm).
PAPER_DIAMETER = 0.5e-3

#: Resistance ranges [Ω] of tendons 1, 2, 3 for bending up to 30° (Sec. III-B).
PAPER_TENDON_RANGES = ((9.65, 10.2), (9.5, 10.5), (9.65, 10.35))

#: Bulk resistivity of 316/304 stainless steel [Ω·m], about 0.7 µΩ·m (handbook value),
#: to compare with the thread's effective resistivity.
STAINLESS_RESISTIVITY = 7.2e-7


@dataclass(frozen=True)
class ConductiveThread:
    """A conductive-thread tendon: ``R = ohm_per_m * l + lead_ohm``.

    Parameters
    ----------
    ohm_per_m : float
        Resistance per metre of active thread, ``ρ / A`` [Ω/m]. Default: the paper's
        18 cm sample, 3.7281 Ω / 0.18 m ≈ 20.71 Ω/m (Sec. III-B).
    lead_ohm : float
        Fixed series resistance [Ω]: leads, contacts and unsensed thread. Default 0:
        assumption: the free sample's LCR reading is all thread (the paper gives no
        contact resistance). For a rig tendon see :meth:`from_span` and
        :func:`rig_tendons`.
    diameter : float
        Thread diameter [m], used for the cross-section ``A = π D² / 4`` (Sec. II-B).

    Examples
    --------
    >>> t = ConductiveThread.paper()
    >>> round(float(t.resistance(0.18)), 4)
    3.7281
    """

    ohm_per_m: float = PAPER_OHM_PER_M
    lead_ohm: float = 0.0
    diameter: float = PAPER_DIAMETER

    def __post_init__(self) -> None:
        if not (np.isfinite(self.ohm_per_m) and self.ohm_per_m > 0):
            raise ValueError(f"ohm_per_m must be positive, got {self.ohm_per_m!r} Ω/m")
        if not (np.isfinite(self.lead_ohm) and self.lead_ohm >= 0):
            raise ValueError(f"lead_ohm must be >= 0, got {self.lead_ohm!r} Ω")
        if not (np.isfinite(self.diameter) and self.diameter > 0):
            raise ValueError(f"diameter must be positive, got {self.diameter!r} m")

    @classmethod
    def paper(cls) -> ConductiveThread:
        """The paper's free thread: 20.71 Ω/m, 0.5 mm, no lead resistance."""
        return cls()

    @classmethod
    def from_span(
        cls,
        lengths: tuple[float, float],
        resistances: tuple[float, float],
        diameter: float = PAPER_DIAMETER,
    ) -> ConductiveThread:
        """The thread that reads ``resistances`` at ``lengths`` (shortest, longest).

        Use it to make a tendon that reproduces a measured range, e.g. the paper's
        tendon 2, 9.5–10.5 Ω over its contraction; the slope and the lead resistance
        follow from the two points.

        Parameters
        ----------
        lengths : (float, float)
            Active lengths [m], shortest first.
        resistances : (float, float)
            Resistances [Ω] at those lengths.
        """
        (l0, l1), (r0, r1) = map(float, lengths), map(float, resistances)
        if not 0 < l0 < l1:
            raise ValueError(f"lengths must be 0 < shortest < longest, got {lengths!r} m")
        if not r1 > r0:
            raise ValueError(
                f"resistances must grow with length, got {resistances!r} Ω for {lengths!r} m"
            )
        slope = (r1 - r0) / (l1 - l0)
        return cls(ohm_per_m=slope, lead_ohm=r1 - slope * l1, diameter=diameter)

    @property
    def area(self) -> float:
        """Cross-section ``A = π D² / 4`` [m²] of the thread's envelope."""
        return np.pi * self.diameter**2 / 4

    @property
    def resistivity(self) -> float:
        """Effective resistivity ``ρ = (R/l) A`` [Ω·m].

        It is the resistivity of the whole 0.5 mm envelope. Fibres fill only part of it,
        so it comes out several times the bulk value of stainless steel
        (:data:`STAINLESS_RESISTIVITY`).
        """
        return self.ohm_per_m * self.area

    def resistance(self, length_m) -> np.ndarray:
        """Resistance [Ω] of the tendon with active length ``length_m`` [m] (any shape)."""
        length = np.asarray(length_m, dtype=float)
        bad = ~(length > 0)
        if np.any(bad):
            raise ValueError(
                f"thread lengths must be positive, got {length[bad].flat[0]!r} m "
                f"({int(bad.sum())} of {length.size} values)"
            )
        return self.ohm_per_m * length + self.lead_ohm

    def length(self, resistance_ohm) -> np.ndarray:
        """Active length [m] that reads ``resistance_ohm`` [Ω]; inverse of :meth:`resistance`."""
        r = np.asarray(resistance_ohm, dtype=float)
        bad = ~(r > self.lead_ohm)
        if np.any(bad):
            raise ValueError(
                f"resistance must exceed lead_ohm = {self.lead_ohm:g} Ω for a positive length, "
                f"got {r[bad].flat[0]!r} Ω ({int(bad.sum())} of {r.size} values)"
            )
        return (r - self.lead_ohm) / self.ohm_per_m


#: The paper's free thread (Sec. III-B).
PAPER_THREAD = ConductiveThread.paper()


def rig_tendons(
    rest_length: float | None = None,
    contraction: float | None = None,
    ranges: tuple[tuple[float, float], ...] = PAPER_TENDON_RANGES,
) -> tuple[ConductiveThread, ...]:
    """Tendons that read the paper's resistance ranges over a contraction, one per range
    (three by default; a rig with more tendons cycles the paper's three ranges).

    Parameters
    ----------
    rest_length : float, optional
        Active length of a tendon at rest [m]; default the ``rest_length`` of
        :class:`~origami_lab.geometry.ManipulatorGeometry`.
    contraction : float, optional
        How much a tendon shortens for the paper's 30° bend [m]. Default
        ``1.5 d θ`` with the geometry's d and θ = 30° (27 mm). Assumption: PCC (eq. 3) with the
        pulled tendon alone shortening while the other two keep their rest length,
        so L drops by d θ / 2 and the pulled tendon by 1.5 d θ.
    ranges : (low, high) pairs, one per tendon
        Resistance [Ω] at the shortest and at the rest length (Sec. III-B).

    Notes
    -----
    The slopes this gives (25–45 Ω/m) exceed the free thread's 20.7 Ω/m: the rig's
    1 Ω range over ~2 cm is more than ``ρ l / A`` of the thread alone can explain. The
    paper does not say why (contacts that change with tension at the pulley, or a
    tendon path longer than the edge contraction are candidates), so these tendons
    reproduce the rig's readings, not the free-thread physics.
    """
    if len(ranges) < 1:
        raise ValueError(f"ranges needs one (low, high) pair per tendon, got {len(ranges)}")
    g = ManipulatorGeometry()
    rest_length = g.rest_length if rest_length is None else rest_length
    contraction = 1.5 * g.d * np.radians(30.0) if contraction is None else contraction
    span = (rest_length - contraction, rest_length)
    return tuple(ConductiveThread.from_span(span, r) for r in ranges)  # type: ignore[return-value]

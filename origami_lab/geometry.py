"""Dimensions of the manipulator, shared by every lab step.

All values are SI (m, rad). Each default names its source: a section or figure of
Parvaresh et al., *Proprioceptive Origami Manipulator*, or "assumption:" where the paper
is silent.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np


def even_tendon_angles(n: int) -> tuple[float, ...]:
    """Angles β_i [rad] of ``n`` tendons evenly spaced from +y (tendon 1 on +y, the rest
    counter-clockwise at 2π/n steps): the paper's layout for n = 3."""
    if isinstance(n, bool) or int(n) != n or n < 3:
        raise ValueError(f"a tube needs at least 3 tendons, got {n!r}")
    return tuple(float(np.pi / 2 + 2 * np.pi * i / n) for i in range(int(n)))


#: Tendon angles β_i [rad] from +x, tendons 1, 2, 3 (Sec. II-D: "tendon 1 positioned
#: along the y-axis"; the other two follow at 120° steps).
TENDON_ANGLES = (np.pi / 2, 7 * np.pi / 6, 11 * np.pi / 6)


def check_tendon_angles(angles) -> np.ndarray:
    """``angles`` [rad] as an array, or a clear error: at least 3, finite, distinct."""
    try:
        a = np.asarray(angles, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"tendon_angles must be numbers [rad], got {angles!r}") from None
    if a.ndim != 1 or len(a) < 3:
        raise ValueError(
            f"tendon_angles needs at least 3 angles [rad], got {np.shape(angles)} "
            f"({angles!r}); geometry.even_tendon_angles(n) gives n evenly spaced ones"
        )
    if not np.all(np.isfinite(a)):
        raise ValueError(f"tendon_angles must be finite [rad], got {tuple(a)}")
    if np.any(np.abs(a) > 4 * np.pi):
        raise ValueError(
            f"tendon_angles must lie in [-4π, 4π] rad, got {tuple(float(x) for x in a)}: "
            "the angles are in radians, as geometry.TENDON_ANGLES"
        )
    gap = np.abs(np.angle(np.exp(1j * (a[:, None] - a[None, :]))))
    gap[np.diag_indices(len(a))] = np.inf
    if np.min(gap) < 1e-6:
        i, j = np.unravel_index(np.argmin(gap), gap.shape)
        deg = tuple(round(float(np.degrees(x)), 3) for x in a)
        raise ValueError(
            f"tendons {min(i, j) + 1} and {max(i, j) + 1} sit at the same angle, in {deg}°: "
            "each tendon needs its own hole (the angles are in radians)"
        )
    return a


@dataclass(frozen=True)
class ManipulatorGeometry:
    """The manipulator's dimensions as the kinematics sees them.

    Parameters
    ----------
    d : float
        Distance from the backbone to each tendon hole [m], the ``d`` of eq. (3).
        Assumption: the paper gives no number; 34.73 mm is where the holes of the default
        crease pattern sit, ``fabrication.YoshimuraPattern().tendon_hole_radius`` (the one
        source of truth; a test keeps the two equal, and :meth:`from_pattern` builds a
        geometry from any pattern).
    rest_length : float
        Length of the backbone with no tendon pulled [m].
        Assumption: the paper gives no overall height; 152.12 mm is the default pattern's
        folded rest height, ``fabrication.YoshimuraPattern().rest_height`` (five units
        and six rings).
    n_links : int
        Number of rigid links ``n`` in eq. (2).
        Assumption: one link per axial unit (Sec. II-D models the backbone as rigid links
        joined by rotary and prismatic joints but gives no ``n``).
    stroke : float
        How far a tendon may shorten from ``rest_length`` [m]: the working range the rig's
        travel limits allow. Assumption: 40 mm, about a quarter of the rest length; the
        paper's bends up to 35° need at most 1.5·d·θ ≈ 32 mm of one tendon. The pattern's
        geometric limit, rings in contact, is far larger (``YoshimuraPattern().stroke``,
        131 mm) but reached only by pulling all three tendons together.
    tendon_angles : tuple of float
        Angles β_i [rad] of the tendons from +x, one per tendon: their number is the
        number of tendons (and of rig channels). Default the paper's three, 90°, 210°,
        330° (Sec. II-D: tendon 1 on +y); :func:`even_tendon_angles` gives n evenly
        spaced ones. At least 3, and distinct: eq. (3)'s least-squares form
        (:func:`origami_lab.kinematics.tendons_to_config`) needs three holes that are
        not on one line.
    """

    d: float = 0.03473
    rest_length: float = 0.15212
    n_links: int = 5
    stroke: float = 0.040
    tendon_angles: tuple[float, ...] = field(default=TENDON_ANGLES)

    def __post_init__(self) -> None:
        if not 0 < self.d < np.inf:
            raise ValueError(f"d must be positive and finite, got {self.d!r} m")
        if not 0 < self.rest_length < np.inf:
            raise ValueError(f"rest_length must be positive and finite, got {self.rest_length!r} m")
        if int(self.n_links) != self.n_links or self.n_links < 1:
            raise ValueError(f"n_links must be an integer >= 1, got {self.n_links!r}")
        if not 0 < self.stroke < self.rest_length:
            raise ValueError(
                f"stroke must be in (0, rest_length={self.rest_length} m), got {self.stroke!r} m"
            )
        check_tendon_angles(self.tendon_angles)
        object.__setattr__(self, "tendon_angles", tuple(float(a) for a in self.tendon_angles))

    @classmethod
    def from_pattern(cls, pattern, **overrides) -> ManipulatorGeometry:
        """The geometry of a folded crease pattern (``fabrication.YoshimuraPattern``).

        ``d`` is the pattern's tendon-hole radius, ``rest_length`` its folded rest height,
        ``n_links`` its number of axial units; ``overrides`` set any field (e.g. ``stroke``).
        The pattern is duck-typed, so this module never imports ``fabrication``.
        """
        fields = {
            "d": pattern.tendon_hole_radius,
            "rest_length": pattern.rest_height,
            "n_links": pattern.n_units,
        }
        fields.update(overrides)
        return cls(**fields)

    @property
    def min_tendon_length(self) -> float:
        """Shortest a tendon can get [m]: ``rest_length - stroke``."""
        return self.rest_length - self.stroke

    @property
    def n_tendons(self) -> int:
        """Number of tendons, ``len(tendon_angles)``: the rig's channel count."""
        return len(self.tendon_angles)

    @property
    def tendon_holes(self) -> np.ndarray:
        """(n_tendons, 2) positions [m] of the tendon holes in the base plane (x, y)."""
        beta = np.asarray(self.tendon_angles)
        return self.d * np.stack([np.cos(beta), np.sin(beta)], axis=-1)


#: Most modules a stack may have (issue 14: stacks of 1–3 modules).
MAX_MODULES = 3


@dataclass(frozen=True)
class StackGeometry:
    """A stack of 1 … 3 modules, each a :class:`ManipulatorGeometry`, base module first.

    **Routing** (the choice made here; the fabrication and the plant follow it):

    * Module k's own tendons end at module k's top plate. They run from the base, through
      every module below k, at their own angle β and radius ``d`` of module k (the holes
      are straight along the tube in each module's body frame, which PCC turns without
      torsion, so a hole keeps its angle β from module to module).
    * No two tendons of the stack share a hole: all angles differ
      (:meth:`uniform` offsets module k's angles by k·(2π/n)/n_modules, so a 3-tendon
      stack of two modules has holes every 60°, of three every 40°).
    * A tendon ending at module k's top has length
      ``l = Σ_{m ≤ k} (L_m − r·θ_m·cos(β − φ_m)) + (k − 1)·plate_thickness``: the arc of
      each module it passes at its angle β and radius r, plus the rigid plates crossed.
      With one module this is ``l_i = L − d·θ·cos(β_i − φ)`` exactly.
    * Its rest length is ``Σ_{m ≤ k} rest_length_m + (k − 1)·plate_thickness`` (the
      motor's home) and it may shorten by module k's ``stroke``.

    Tendons are numbered module by module: module 1's first, then module 2's, …; they
    are the rig's channels in that order (``tendon_module`` says whose each one is).

    Parameters
    ----------
    modules : tuple of ManipulatorGeometry
        The modules, base first, 1 to :data:`MAX_MODULES`.
    plate_thickness : float
        Thickness of each rigid plate joining two modules [m], ≥ 0. Assumption: 0, the
        plates thin against the modules (a module's top ring is the next one's base).
    """

    modules: tuple[ManipulatorGeometry, ...] = (ManipulatorGeometry(),)
    plate_thickness: float = 0.0

    def __post_init__(self) -> None:
        mods = self.modules
        if isinstance(mods, ManipulatorGeometry):
            mods = (mods,)
        try:
            mods = tuple(mods)
        except TypeError:
            raise ValueError(
                f"modules must be a sequence of ManipulatorGeometry, got {self.modules!r}"
            ) from None
        if not 1 <= len(mods) <= MAX_MODULES:
            raise ValueError(f"a stack has 1 to {MAX_MODULES} modules, got {len(mods)}")
        for k, m in enumerate(mods):
            if not isinstance(m, ManipulatorGeometry):
                raise ValueError(
                    f"module {k + 1} must be a ManipulatorGeometry, got {type(m).__name__}"
                )
        if not 0 <= self.plate_thickness < np.inf:
            raise ValueError(
                f"plate_thickness must be ≥ 0 and finite, got {self.plate_thickness!r} m"
            )
        object.__setattr__(self, "modules", mods)
        object.__setattr__(self, "plate_thickness", float(self.plate_thickness))
        # All holes distinct across the stack: an upper module's tendon needs its own hole
        # in every module below it.
        beta = np.asarray(self.tendon_angles)
        gap = np.abs(np.angle(np.exp(1j * (beta[:, None] - beta[None, :]))))
        gap[np.diag_indices(len(beta))] = np.inf
        if np.min(gap) < 1e-6:
            i, j = sorted(np.unravel_index(np.argmin(gap), gap.shape))
            mi, mj = self.tendon_module[i] + 1, self.tendon_module[j] + 1
            raise ValueError(
                f"tendons {i + 1} (module {mi}) and {j + 1} (module {mj}) of the stack sit at "
                f"the same angle {np.degrees(beta[i]):.3f}°: an upper module's tendons pass "
                "through the lower modules and need their own holes (offset the angles, as "
                "StackGeometry.uniform does)"
            )

    @classmethod
    def uniform(
        cls, n_modules: int, module: ManipulatorGeometry | None = None, **kw
    ) -> StackGeometry:
        """``n_modules`` copies of ``module`` (default the paper's), module k's tendon
        angles turned by k·(2π/n)/n_modules (k = 0 for the base) so no holes are shared."""
        if isinstance(n_modules, bool) or int(n_modules) != n_modules:
            raise ValueError(f"n_modules must be an integer, got {n_modules!r}")
        if not 1 <= n_modules <= MAX_MODULES:
            raise ValueError(f"a stack has 1 to {MAX_MODULES} modules, got {n_modules}")
        g = ManipulatorGeometry() if module is None else module
        step = 2 * np.pi / g.n_tendons / int(n_modules)
        mods = tuple(
            replace(g, tendon_angles=tuple(a + k * step for a in g.tendon_angles))
            for k in range(int(n_modules))
        )
        return cls(mods, **kw)

    @property
    def n_modules(self) -> int:
        """Number of modules."""
        return len(self.modules)

    @property
    def n_tendons(self) -> int:
        """Tendons of the whole stack (the rig's channels), module by module."""
        return sum(m.n_tendons for m in self.modules)

    @property
    def tendon_module(self) -> tuple[int, ...]:
        """Index (0-based) of the module at whose top each tendon ends."""
        return tuple(k for k, m in enumerate(self.modules) for _ in range(m.n_tendons))

    @property
    def tendon_angles(self) -> tuple[float, ...]:
        """Angle β [rad] of each tendon of the stack, in the body frame of every module."""
        return tuple(a for m in self.modules for a in m.tendon_angles)

    @property
    def tendon_radii(self) -> tuple[float, ...]:
        """Distance [m] of each tendon from the backbone: its own module's ``d``."""
        return tuple(m.d for m in self.modules for _ in range(m.n_tendons))

    @property
    def rest_lengths(self) -> np.ndarray:
        """(n_tendons,) rest length [m] of each tendon: the modules it spans and plates."""
        tops = np.cumsum([m.rest_length for m in self.modules])
        k = np.asarray(self.tendon_module)
        return tops[k] + k * self.plate_thickness

    @property
    def min_tendon_lengths(self) -> np.ndarray:
        """(n_tendons,) shortest length [m] of each tendon: rest − its module's stroke."""
        strokes = np.asarray([self.modules[k].stroke for k in self.tendon_module])
        return self.rest_lengths - strokes

    @property
    def rest_height(self) -> float:
        """Height of the straight stack at rest [m], plates included."""
        return float(
            sum(m.rest_length for m in self.modules) + (self.n_modules - 1) * self.plate_thickness
        )

    @property
    def n_links(self) -> int:
        """Links of the whole backbone, Σ of the modules' ``n_links``."""
        return sum(m.n_links for m in self.modules)

    def module_tendons(self, k: int) -> slice:
        """The slice of the stack's tendon axis that holds module ``k``'s (0-based) own."""
        if not 0 <= k < self.n_modules:
            raise ValueError(f"module index must be in [0, {self.n_modules}), got {k!r}")
        start = sum(m.n_tendons for m in self.modules[:k])
        return slice(start, start + self.modules[k].n_tendons)

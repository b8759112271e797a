"""Rigid bodies as the robot readers assemble them: joint kinds, the magnitudes no robot has, the check of a
link's mass and inertia, and a body merged from parts (the parallel-axis theorem). Shared by the URDF reader
(soarobot.model.chain) and the MJCF reader (soarobot.model.mjcf_reader), so that both judge a link alike."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..foundation.errors import SoarobotError

REVOLUTE, PRISMATIC = 0, 1

# Above these a model is no robot and its dynamics would overflow: lengths (link offsets, centres of mass) in m,
# link masses in kg, rotational inertias in kg·m². The largest industrial arms are a few metres and tonnes.
MAX_LENGTH = 1e4

MAX_MASS = 1e8

MAX_INERTIA = MAX_MASS * MAX_LENGTH**2


def principal_moments(inertia) -> np.ndarray:
    """The principal moments of a symmetric 3×3 rotational inertia, ascending."""
    I = np.asarray(inertia, dtype=np.float64)
    return np.linalg.eigvalsh((I + I.T) / 2)


def _roundoff(I) -> float:
    """What counts as round-off in a rotational inertia: 1e-9 of its largest entry, and anything below
    1e-15 kg·m² (MuJoCo's mjMINVAL; CAD exports write 1e-35 for zero)."""
    return 1e-9 * float(np.abs(I).max()) + 1e-15


def check_arrays(kind: str, robot, shapes: dict) -> None:
    """The first checks a SerialChain and a KinematicTree share (``kind``, "chain" or "tree", names it): at least
    one moving joint, a link name more than joints, and each array named in ``shapes`` of its shape."""
    n = robot.dof
    if n == 0:
        raise SoarobotError(f"{kind} {robot.name!r} has no moving joints")
    if len(robot.link_names) != n + 1:
        raise SoarobotError(f"{kind} {robot.name!r}: {n} joints need {n + 1} link names, got {len(robot.link_names)}")
    for key, shape in shapes.items():
        if getattr(robot, key).shape != shape:
            raise SoarobotError(
                f"{kind} {robot.name!r}: {key} must have shape {shape}, got {getattr(robot, key).shape}"
            )


def check_axis(joint: str, axis) -> None:
    """A joint's axis is a unit vector (to 1e-9)."""
    norm = float(np.linalg.norm(axis))
    if abs(norm - 1.0) > 1e-9:
        raise SoarobotError(f"joint {joint!r}: axis {axis.tolist()} is not a unit vector (norm {norm:.12g})")


def check_link_inertia(link: str, mass: float, inertia, *, strict: bool = False) -> str | None:
    """Refuse what no rigid body can be: a mass or inertia that is not finite, a negative mass, an inertia
    that is not symmetric or has a negative principal moment beyond round-off, and magnitudes no robot has.
    Point masses (zero inertia), degenerate inertias (a rod) and zero-mass bodies carrying inertia pass.

    Principal moments that break the triangle inequality A + B ≥ C (beyond round-off) are returned as a
    message for the caller to warn with, or refused when ``strict``. Returns None otherwise."""
    if not np.isfinite(mass):
        raise SoarobotError(f"link {link!r}: mass is not finite: {mass}")
    if mass < 0:
        raise SoarobotError(f"link {link!r}: mass must be ≥ 0, got {mass}")
    if mass > MAX_MASS:
        raise SoarobotError(f"link {link!r}: mass {mass} kg is beyond the {MAX_MASS:g} kg a robot link can have")
    I = np.asarray(inertia, dtype=np.float64)
    if I.shape != (3, 3) or not np.isfinite(I).all():
        raise SoarobotError(f"link {link!r}: inertia must be a finite 3×3 matrix, got {I.tolist()}")
    if np.abs(I).max() > MAX_INERTIA:
        raise SoarobotError(
            f"link {link!r}: inertia {I.tolist()} is beyond the {MAX_INERTIA:g} kg·m² a robot link can have"
        )
    tol = _roundoff(I)
    if np.abs(I - I.T).max() > tol:
        raise SoarobotError(f"link {link!r}: inertia is not symmetric: {I.tolist()}")
    eig = principal_moments(I)
    if eig[0] < -tol:
        raise SoarobotError(
            f"link {link!r}: inertia has a negative principal moment (principal moments {eig.tolist()} kg·m²)"
        )
    if eig[0] + eig[1] < eig[2] - tol:
        msg = (
            f"link {link!r}: principal moments {[float(f'{e:.6g}') for e in eig]} kg·m² break the triangle "
            "inequality A + B ≥ C"
        )
        if strict:
            raise SoarobotError(msg + " (refused in strict mode)")
        return msg
    return None


# ---------------------------------------------------------------------------------------------------------
# Singular mass matrices (a moving joint that carries nothing)
# ---------------------------------------------------------------------------------------------------------


@dataclass
class Body:
    """A rigid body being assembled from URDF links: mass, COM and inertia about the COM, in one frame."""

    mass: float = 0.0
    com: np.ndarray = field(default_factory=lambda: np.zeros(3))
    inertia: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))

    def add(self, mass: float, com: np.ndarray, inertia: np.ndarray) -> None:
        """Merge another body given in this body's frame (parallel-axis theorem about the new COM). A
        zero-mass body adds its rotational inertia, as Pinocchio's ``Inertia`` sum does."""
        total = self.mass + mass
        # With no mass at all the centre of mass is arbitrary (it moves no inertia): an empty body takes the
        # added one's (a lone zero-mass link keeps its own, so a URDF reads back as written), else it stays.
        empty = self.mass == 0 and not self.inertia.any()
        c = (self.mass * self.com + mass * com) / total if total > 0 else (com if empty else self.com)

        def shift(m, r):
            d = r - c
            return m * (d @ d * np.eye(3) - np.outer(d, d))

        self.inertia = self.inertia + shift(self.mass, self.com) + inertia + shift(mass, com)
        self.mass, self.com = total, c

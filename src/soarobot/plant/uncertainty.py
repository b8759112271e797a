"""The uncertainties the thesis names but never models (§1, §5; issue 16, item 1): a payload of unknown mass,
centre of mass and inertia at the flange, joint friction (viscous + Coulomb), and CAD inertias wrong parameter by
parameter. Each gives a *true* robot for the plant; the controller keeps its nominal model.

- :data:`RATED_PAYLOAD`, :func:`payload_parameters`: the payload as 10 inertial parameters in the tip frame
  (tool0 on the IRB 6620: z out of the flange), in :mod:`soarobot.recursions.regressors`' order.
- :func:`with_friction`, :func:`assumed_friction`: viscous and Coulomb coefficients per joint on the chain; the
  MJCF writer turns them into MuJoCo's joint ``damping`` and ``frictionloss`` (a constraint, deterministic).
- :func:`perturb_inertial`: every link's 10 parameters perturbed independently by a seeded draw, in the
  mass / centre-of-mass / principal-moments-with-rotation form, which keeps each body's pseudo-inertia positive
  definite (checked).
- :class:`soarobot.plant.payload.PayloadPlant`: the MuJoCo plant of such a robot, whose payload can be
  set, changed or dropped at given times.
"""

from __future__ import annotations

import math

import numpy as np

from ..model.chain import SerialChain
from ..foundation.errors import SoarobotError
from ..recursions.regressors import body_parameters, pseudo_inertia

# The rated IRB 6620 payload (catalogue: 150 kg; shared/reference/irb6620.md §2, §7.6), in the tool0 frame (z out
# of the flange): its centre of mass 0.3 m out along the flange axis, the placement irb6620.md §7.6 suggests;
# its inertia about the centre of mass that of a uniform 0.4 × 0.4 × 0.2 m block (x, y, z of tool0), an
# assumption (ABB's load-diagram inertia J0 is in the product specification, which is not available to us).
RATED_PAYLOAD = (
    150.0,
    (0.0, 0.0, 0.3),
    np.diag([150.0 / 12 * (0.4**2 + 0.2**2), 150.0 / 12 * (0.4**2 + 0.2**2), 150.0 / 12 * (0.4**2 + 0.4**2)]),
)
PAYLOADS = {"rated": RATED_PAYLOAD}

# Assumed joint friction, our own assumption: ABB publishes none for the IRB 6620, and no published identification
# of an arm of its class with absolute friction values was found (models/irb6620/README.md, "Joint friction",
# lists what was searched and the values per joint). Coulomb friction = COULOMB_SHARE of the joint's effort limit;
# viscous friction gives another VISCOUS_SHARE of the effort limit at the joint's maximum speed.
COULOMB_SHARE = 0.02
VISCOUS_SHARE = 0.02


def payload_parameters(payload) -> np.ndarray:
    """10 inertial parameters (about the tip frame's origin, in its axes) of ``payload``: a preset name
    ("rated"), a (mass, com, inertia about the com) triple in the tip frame, or 10 parameters."""
    if isinstance(payload, str):
        if payload not in PAYLOADS:
            raise SoarobotError(f"unknown payload preset {payload!r}; choose one of {list(PAYLOADS)}")
        payload = PAYLOADS[payload]
    if isinstance(payload, (tuple, list)) and len(payload) == 3:
        m, c, I = float(payload[0]), np.asarray(payload[1], float), np.asarray(payload[2], float)
        if not (math.isfinite(m) and m > 0) or c.shape != (3,) or I.shape != (3, 3):
            raise SoarobotError(f"payload: need mass > 0, a 3-vector com and a 3×3 inertia, got {payload!r}")
        p = body_parameters(m, c, I)
    else:
        p = np.asarray(payload, dtype=np.float64)
        if p.shape != (10,) or not np.isfinite(p).all():
            raise SoarobotError(f"payload: need a preset name, (mass, com, inertia) or 10 parameters, got {payload!r}")
    check_consistent(p, "payload")
    return p


def check_consistent(pi, what: str, tol: float = 0.0) -> float:
    """The smallest eigenvalue of the pseudo-inertia of 10 parameters; raises naming ``what`` if it is ≤ tol."""
    lam = float(np.linalg.eigvalsh(pseudo_inertia(pi)).min())
    if not lam > tol:
        raise SoarobotError(
            f"{what}: inertial parameters are not physically consistent (pseudo-inertia's smallest "
            f"eigenvalue {lam:.3e})"
        )
    return lam


def assumed_friction(
    chain: SerialChain, coulomb_share: float = COULOMB_SHARE, viscous_share: float = VISCOUS_SHARE
) -> tuple[np.ndarray, np.ndarray]:
    """(viscous N·m·s/rad, Coulomb N·m) per joint by the documented assumption: Coulomb = coulomb_share × the
    effort limit, viscous = viscous_share × the effort limit / the maximum speed."""
    lim = np.asarray(chain.effort_limits, float)
    vel = np.asarray(chain.velocity_limits, float)
    if not (np.isfinite(lim).all() and np.isfinite(vel).all() and (vel > 0).all()):
        raise SoarobotError(f"assumed_friction: chain {chain.name!r} needs finite effort and velocity limits")
    return viscous_share * lim / vel, coulomb_share * lim


def with_friction(chain: SerialChain, viscous=None, coulomb=None) -> SerialChain:
    """The chain with viscous (``damping``) and Coulomb (``friction``) coefficients per joint, default
    :func:`assumed_friction`. Both must be ≥ 0."""
    if viscous is None or coulomb is None:
        fv, fc = assumed_friction(chain)
        viscous = fv if viscous is None else viscous
        coulomb = fc if coulomb is None else coulomb
    fv = np.broadcast_to(np.asarray(viscous, float), (chain.dof,)).copy()
    fc = np.broadcast_to(np.asarray(coulomb, float), (chain.dof,)).copy()
    for name, a in (("viscous", fv), ("coulomb", fc)):
        if not (np.isfinite(a).all() and (a >= 0).all()):
            raise SoarobotError(f"with_friction: {name} coefficients must be finite and ≥ 0, got {a.tolist()}")
    return chain.replace(damping=fv, friction=fc)


def _rotation(axis_angle: np.ndarray) -> np.ndarray:
    th = float(np.linalg.norm(axis_angle))
    if th == 0:
        return np.eye(3)
    k = axis_angle / th
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(th) * K + (1 - math.cos(th)) * K @ K


def perturb_inertial(chain: SerialChain, spread: float = 0.3, seed: int = 0) -> SerialChain:
    """The chain with every link's 10 inertial parameters perturbed independently, in the form mass, centre of
    mass, principal moments and principal axes (10 numbers per link), by a seeded draw:

    - mass × (1 + u), u uniform in [−spread, spread];
    - each centre-of-mass coordinate + u·r, r the link's radius of gyration √(tr Ī_c / 2m);
    - each principal moment × (1 + u), redrawn until the three satisfy the strict triangle inequality;
    - the principal axes turned by a rotation of uniform random axis and angle up to spread rad.

    Every body then has m > 0 and a positive-definite second moment about its centre of mass, so its 4×4
    pseudo-inertia is positive definite (Wensing, Kim & Slotine 2018); this is checked. ``spread`` in (0, 1);
    0.3 is the ±30 % per link of the shipped model's provenance (models/irb6620/README.md)."""
    if not (0 < spread < 1):
        raise SoarobotError(f"perturb_inertial: spread must be in (0, 1), got {spread}")
    rng = np.random.default_rng(seed)
    masses, coms, inertias = chain.masses.copy(), chain.coms.copy(), chain.inertias.copy()
    for k in range(chain.dof):
        m, c, Ic = float(chain.masses[k]), chain.coms[k], chain.inertias[k]
        d, R = np.linalg.eigh((Ic + Ic.T) / 2)
        r = math.sqrt(max(np.trace(Ic), 0.0) / (2 * m)) if m > 0 else 0.0
        m2 = m * (1 + rng.uniform(-spread, spread))
        c2 = c + rng.uniform(-spread, spread, 3) * r
        for _ in range(1000):
            d2 = d * (1 + rng.uniform(-spread, spread, 3))
            if (d2 > 0).all() and (2 * d2.max() < d2.sum()):  # strict triangle inequality
                break
        else:
            raise SoarobotError(
                f"perturb_inertial: link {chain.link_names[k + 1]!r} has principal moments "
                f"{d.tolist()} that no draw keeps physical"
            )
        ax = rng.standard_normal(3)
        Rq = _rotation(ax / np.linalg.norm(ax) * rng.uniform(0, spread)) @ R
        masses[k], coms[k], inertias[k] = m2, c2, Rq @ np.diag(d2) @ Rq.T
    out = chain.replace(masses=masses, coms=coms, inertias=(inertias + inertias.transpose(0, 2, 1)) / 2)
    for k, pi in enumerate(out.inertial_parameters()):
        check_consistent(pi, f"perturb_inertial link {chain.link_names[k + 1]!r}")
    return out

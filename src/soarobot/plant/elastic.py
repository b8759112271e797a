"""The unmodelled dynamics of the realistic MuJoCo plant (issue 28, item 1): elastic joints and Stribeck friction.

**Elastic joints (two-mass model, Spong 1987).** Each joint gets a rotor: a body beside the link (same parent,
same frame) with its own hinge ``<joint>_rotor`` on the joint's axis, carrying the motor's inertia reflected
through the gear, J_r = J_m N², as the hinge's ``armature`` (the rotor's own body is a 1 g point on the axis,
so it adds no gravity torque and no inertia of its own worth counting). A fixed tendon of length θ − q (rotor
minus link angle, both at the joint side) with ``stiffness`` k and ``damping`` c is the gear's spring: it
exerts −k(θ − q) − c(θ̇ − q̇) on the rotor and the opposite on the link. The motor is moved from the link
hinge to the rotor hinge, and so are the joint's viscous damping and Coulomb friction (the gear's). This is
Spong's reduced model: the rotor's kinetic energy is its spin alone (armature is a diagonal term of the
rotor's own dof), the gear's spring is linear. Chosen over an equality constraint tuned by ``solref`` because
the tendon's k and c are the model's own numbers, with no constraint softness in between. One joint's natural
frequency with the link's inertia J_l about its axis is √(k (1/J_r + 1/J_l)) (tests/test_plant_realistic.py).

**Friction (Armstrong-Hélouvry, Dupont & Canudas de Wit 1994, the Stribeck curve):**
τ_f(v) = (F_c + (F_s − F_c) e^(−(|v|/v_s)^δ)) sgn v + F_v v. MuJoCo gives its Coulomb part F_c as the joint's
``frictionloss`` (a constraint, made nearly hard: it holds the joint at rest, without chattering) and F_v as
``damping``; the
Stribeck excess (F_s − F_c) e^(−(|v|/v_s)^δ) sgn v is applied each physics step as a joint force, with sgn
smoothed as tanh(v/v_ε), v_ε = v_s/100 (ours: a switching sign would chatter under explicit integration).
"""

from __future__ import annotations

import os

import numpy as np
from ..foundation._numba import njit

from ..foundation.errors import SoarobotError

# The name of an elastic joint's rotor hinge: the link joint's name and this (written here, found by the MuJoCo plant)
ROTOR_SUFFIX = "_rotor"
ROTOR_MASS = 1e-3  # kg, the rotor body's own mass (MuJoCo needs a moving body to have one)
ROTOR_BODY_INERTIA = 1e-6  # kg·m², its own principal moments
STRIBECK_SMOOTHING = 0.01  # v_ε / v_s
# The friction-loss constraint made nearly hard (ours): with MuJoCo's defaults (solref 0.02 s, solimp 0.9-0.95) a
# light joint slides at 0.984 F_c and creeps at 0.13 rad/s under 0.9 F_c; with these it slides at F_c and creeps
# at 4e-6 rad/s (tests/test_plant_realistic.py). MuJoCo keeps the time constant ≥ 2 physics steps itself.
FRICTION_SOLREF = [5e-4, 1.0]
FRICTION_SOLIMP = [0.9999, 0.9999, 0.001, 0.5, 2.0]


def stribeck_friction(v, coulomb, static, stribeck_velocity, viscous, exponent: float = 2.0) -> np.ndarray:
    """The Stribeck friction torque τ_f(v) of Armstrong-Hélouvry et al. (1994), exact sign, per joint."""
    v = np.asarray(v, dtype=np.float64)
    return (coulomb + (static - coulomb) * np.exp(-((np.abs(v) / stribeck_velocity) ** exponent))) * np.sign(
        v
    ) + viscous * v


def stribeck_excess(v, coulomb, static, stribeck_velocity, exponent: float = 2.0) -> np.ndarray:
    """The force the plant adds to MuJoCo's Coulomb and viscous friction: −(F_s − F_c) e^(−(|v|/v_s)^δ) ·
    tanh(v/v_ε) (it opposes the motion)."""
    v = np.asarray(v, dtype=np.float64)
    return (
        -(static - coulomb)
        * np.exp(-((np.abs(v) / stribeck_velocity) ** exponent))
        * np.tanh(v / (STRIBECK_SMOOTHING * stribeck_velocity))
    )


@njit(cache=True)
def stribeck_kernel(v, coulomb, static, stribeck_velocity, out):
    """:func:`stribeck_excess` at δ = 2 into ``out``, joint by joint; the realistic plant's friction in both closed
    loops (numpy's own tanh may differ from the C library's in the last bit)."""
    smooth = STRIBECK_SMOOTHING * stribeck_velocity
    for i in range(v.shape[0]):
        r = abs(v[i]) / stribeck_velocity
        out[i] = -(static[i] - coulomb[i]) * np.exp(-(r * r)) * np.tanh(v[i] / smooth)


def realistic_model(
    path: str, joint_names, *, stiffness=None, damping=None, rotor_inertia=None, viscous=None, coulomb=None
):
    """(mjModel, note): the MJCF ``path`` with, for every joint of ``joint_names``, an elastic gear (with
    ``stiffness`` N·m/rad, ``damping`` N·m·s/rad and reflected ``rotor_inertia`` kg·m², all per joint; None for
    a rigid joint, which still takes ``rotor_inertia`` as armature) and joint friction (``viscous``, ``coulomb`` per joint; None leaves the MJCF's). Visual geoms
    are left out (MuJoCo's ``discardvisual``: they collide with nothing)."""
    import mujoco

    path = os.fspath(path)
    try:
        spec = mujoco.MjSpec.from_file(path)
    except ValueError as e:
        raise SoarobotError(f"MJCF {path} could not be loaded: {e}") from None
    spec.compiler.discardvisual = True
    n = len(joint_names)
    per = {}
    for key, v in (
        ("stiffness", stiffness),
        ("damping", damping),
        ("rotor_inertia", rotor_inertia),
        ("viscous", viscous),
        ("coulomb", coulomb),
    ):
        if v is not None:
            a = np.broadcast_to(np.asarray(v, dtype=np.float64), (n,))
            if not (np.isfinite(a).all() and (a >= 0).all()):
                raise SoarobotError(f"{key} must be finite and ≥ 0 per joint, got {a.tolist()}")
            per[key] = a
    if stiffness is not None and not ((per["stiffness"] > 0).all() and (per["rotor_inertia"] > 0).all()):
        raise SoarobotError("an elastic joint needs stiffness > 0 and rotor_inertia > 0")
    notes = []
    for k, name in enumerate(joint_names):
        joint = spec.joint(name)
        if joint is None:
            raise SoarobotError(f"MJCF {path} has no joint {name!r}")
        if stiffness is None:
            driven = joint
            if "rotor_inertia" in per:  # a rigid joint still carries its motor's inertia
                joint.armature = float(per["rotor_inertia"][k]) + float(joint.armature)
        else:
            driven = _add_rotor(spec, joint, name, per["stiffness"][k], per["damping"][k], per["rotor_inertia"][k])
        if "viscous" in per:
            driven.damping = _coefficient(driven.damping, per["viscous"][k])
        if "coulomb" in per:
            driven.frictionloss = float(per["coulomb"][k])
            driven.solref_friction, driven.solimp_friction = FRICTION_SOLREF, FRICTION_SOLIMP
    if stiffness is not None:
        notes.append(f"{n} elastic joints (rotor hinges '<joint>{ROTOR_SUFFIX}' and spring tendons)")
    elif rotor_inertia is not None:
        notes.append("the motors' reflected inertia as joint armature")
    if viscous is not None or coulomb is not None:
        notes.append("joint friction set on the " + ("rotors" if stiffness is not None else "joints"))
    try:
        model = spec.compile()
    except ValueError as e:
        raise SoarobotError(f"MJCF {path} with the realistic plant's changes could not be compiled: {e}") from None
    return model, "the MJCF without visual geoms, with " + " and ".join(notes)


def _add_rotor(spec, joint, name: str, k: float, c: float, inertia: float):
    """The rotor hinge of ``joint`` and its spring tendon; the joint's motor moved to the rotor. Returns the rotor
    hinge (which then carries the joint's friction)."""
    import mujoco

    link = joint.parent
    parent = link.parent
    rotor = parent.add_body(name=name + "_rotor_body", pos=link.pos, quat=link.quat)
    rotor.mass = ROTOR_MASS
    rotor.ipos = joint.pos
    rotor.inertia = [ROTOR_BODY_INERTIA] * 3
    rotor.explicitinertial = True
    hinge = rotor.add_joint(name=name + ROTOR_SUFFIX, type=mujoco.mjtJoint.mjJNT_HINGE, axis=joint.axis, pos=joint.pos)
    hinge.armature = float(inertia) + float(joint.armature)
    hinge.damping = _coefficient(joint.damping, _first(joint.damping))
    hinge.frictionloss = float(joint.frictionloss)
    joint.armature, joint.frictionloss = 0.0, 0.0
    joint.damping = _coefficient(joint.damping, 0.0)
    tendon = spec.add_tendon(name=name + "_gear")
    tendon.stiffness = _coefficient(tendon.stiffness, k)
    tendon.damping = _coefficient(tendon.damping, c)
    tendon.wrap_joint(name + ROTOR_SUFFIX, 1.0)
    tendon.wrap_joint(name, -1.0)
    tendon.springlength = [0.0, 0.0]
    motors = [a for a in spec.actuators if a.target == name]
    if len(motors) != 1:
        raise SoarobotError(f"MJCF joint {name!r} needs exactly one motor acting on it, found {len(motors)}")
    motors[0].target = name + ROTOR_SUFFIX
    return hinge


def _first(value) -> float:
    """The linear coefficient of a MuJoCo spring or damper attribute (a number, or in MuJoCo 4 a vector whose
    first entry is linear and the rest polynomial terms)."""
    return float(np.ravel(value)[0])


def _coefficient(like, linear: float):
    """``linear`` in the form of ``like``: a number, or a vector with the polynomial terms zero."""
    if np.ndim(like) == 0:
        return float(linear)
    out = np.zeros(np.shape(like))
    out[0] = linear
    return out

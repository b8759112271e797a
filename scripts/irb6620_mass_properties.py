"""Derive the IRB 6620 link mass properties of models/irb6620/irb6620.toml from the CAD-based S2 model.

S2 (Rhoban/placo-examples models/6axis/robot.urdf, ABB's M2004 envelope solids) gives each body's mass,
COM and inertia about the COM in its own onshape-to-robot frame, at solid-steel density. This script
places those frames at the zero pose with S2's joint origins, rotates the COMs and inertias into world
axes (= the ROS-I link axes, all parallel to world at zero pose), expresses each COM relative to its
ROS-I link origin, and scales every mass and inertia by k = 900 kg / (sum of S2 masses), the catalogue
weight. It prints the values at full precision as TOML, for pasting into the parameter file.

S2's joint rotations are written there rounded (1.5708, 3.14159); they are multiples of π/2 (the other
entries' residuals are ≤ 1e-14 rad), so each frame rotation is snapped to its exact signed permutation.
"""

import numpy as np

from soarobot.model.spatial import rpy_to_matrix


# S2 joints at zero pose: (xyz, rpy) of each child frame in its parent frame.
S2_JOINTS = [
    ((0.0, 0.0, 0.23), (0.0, 0.0, 0.0)),  # r1: base -1 -> column -2
    ((0.32, -0.1305, 0.45), (-1.5708, 0.0, 0.0)),  # r2: -2 -> lower arm -3
    ((0.0, -0.975, -0.0955), (0.0, 0.0, 0.0)),  # r3: -3 -> axis-3 housing -4
    ((0.182, -0.2, 0.226), (3.14159, -1.5708, 0.0)),  # r4: -4 -> forearm -5
    ((-0.095, 0.0, 0.705), (-3.14159, -1.5708, 0.0)),  # r5: -5 -> wrist -6
    ((0.163, 0.0, 0.095), (-3.14159, -1.5708, 0.0)),  # r6: -6 -> flange -7
]
# S2 inertial blocks: mass, COM (own frame), ixx iyy izz ixy ixz iyz about the COM (own frame).
S2_BODIES = [
    (
        "base_link",
        773.632,
        (-0.13157, -0.000324731, 0.10665),
        (25.5752, 53.1654, 73.7359, -0.133182, 0.412189, -0.00689753),
    ),
    ("link_1", 641.051, (0.148912, 0.0326312, 0.29935), (27.6361, 44.7432, 35.4588, -2.19497, -12.801, -2.63954)),
    (
        "link_2",
        321.848,
        (0.000201766, -0.418032, -0.0878342),
        (31.095, 2.70569, 31.8061, 0.00543582, 0.000711824, -2.95953),
    ),
    ("link_3", 390.365, (-0.0481335, -0.117643, 0.233825), (11.6726, 11.6131, 10.7651, -1.57606, 1.44385, 2.03075)),
    (
        "link_4",
        282.092,
        (-0.0139217, 1.09139e-05, 0.391175),
        (11.3515, 13.4161, 3.91566, 0.000254355, 0.635368, -0.000599466),
    ),
    (
        "link_5",
        48.6088,
        (0.0363042, -4.46348e-08, 0.09713),
        (0.191995, 0.381344, 0.353244, -6.15611e-08, 0.00953206, 1.74478e-07),
    ),
    (
        "link_6",
        7.065,
        (5.76129e-17, 9.49046e-06, 0.018941),
        (0.0177307, 0.0177254, 0.0340227, -4.85198e-22, -2.28477e-18, 3.4598e-06),
    ),
]
# ROS-I link origins in world at zero pose (irb6620.md §3).
ROSI_ORIGINS = {
    "base_link": (0, 0, 0),
    "link_1": (0, 0, 0),
    "link_2": (0.32, 0, 0.68),
    "link_3": (0.32, 0, 1.655),
    "link_4": (0.32, 0, 1.855),
    "link_5": (1.207, 0, 1.855),
    "link_6": (1.407, 0, 1.855),
}
CATALOGUE_MASS = 900.0


def main():
    frames = [np.eye(4)]
    for xyz, rpy in S2_JOINTS:
        X = np.eye(4)
        X[:3, :3] = np.round(rpy_to_matrix(rpy))
        X[:3, 3] = xyz
        frames.append(frames[-1] @ X)
    k = CATALOGUE_MASS / sum(b[1] for b in S2_BODIES)
    print(f"# k = {k!r}")
    for (name, m, c, (ixx, iyy, izz, ixy, ixz, iyz)), T in zip(S2_BODIES, frames):
        R = T[:3, :3]
        I = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        Iw = k * (R @ I @ R.T)
        com = T[:3, :3] @ np.array(c) + T[:3, 3] - np.array(ROSI_ORIGINS[name], float)
        print(f"[link.{name}]")
        print(f"mass = {k * m!r}")
        print(f"com = [{', '.join(repr(float(v)) for v in com)}]")
        print(
            "inertia = { "
            + ", ".join(
                f"{key} = {float(Iw[i, j])!r}"
                for key, (i, j) in [
                    ("ixx", (0, 0)),
                    ("iyy", (1, 1)),
                    ("izz", (2, 2)),
                    ("ixy", (0, 1)),
                    ("ixz", (0, 2)),
                    ("iyz", (1, 2)),
                ]
            )
            + " }"
        )
        ev = np.linalg.eigvalsh(Iw)
        print(f"# principal moments {ev.tolist()}, A + B - C = {float(ev[0] + ev[1] - ev[2])!r}")


if __name__ == "__main__":
    main()

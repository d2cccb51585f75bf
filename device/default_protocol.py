"""The default protocol (thesis §2.2.3.1): 10 path-following then 10 target-reaching tasks, SI units.

Built to fit DEFAULT_WORKSPACE (x ±90 mm, y −70…+5 mm, task plane z = 0).  Variability factors:
path-following — number/size of obstacles (1–5, R_o 4–8 mm), length (80–190 mm) and shape (1–6 middle
points scattered by 6–15 mm), tube width r (0.5–2 mm); target-reaching — number of targets (3–8),
centre–target distance R (15–32 mm), constraint strength K (0.3–1.5 N/mm).  Seeds fixed: the same
protocol everywhere, forever.
"""

from __future__ import annotations

from device.contract import DEFAULT_PROTOCOL_NAME
from device.tasks import PathTaskSpec, TargetTaskSpec

__all__ = [
    "DEFAULT_PROTOCOL",
    "DEFAULT_PROTOCOL_NAME",
    "DEFAULT_PATH_TASKS",
    "DEFAULT_TARGET_TASKS",
    "DEFAULT_TASK_NAMES",
]

MM = 1e-3
CENTRE_Y = -32.5 * MM

# (start xy mm, end xy mm, n_middle, scale mm, n_obstacles, R_o mm, tube r mm, K N/mm, seed)
_PATHS = [
    ((-60, -32.5), (60, -32.5), 2, 8, 2, 5, 1.0, 0.5, 101),
    ((-70, -30), (70, -35), 3, 10, 3, 5, 1.0, 0.5, 102),
    ((-80, -40), (80, -25), 4, 12, 4, 4, 0.8, 0.6, 103),
    ((-50, -50), (50, -15), 2, 8, 2, 7, 1.5, 0.5, 104),
    ((-75, -20), (75, -45), 5, 10, 5, 4, 0.5, 0.7, 105),
    ((-40, -32.5), (40, -32.5), 1, 10, 1, 8, 2.0, 0.4, 106),
    ((-80, -55), (80, -10), 3, 6, 3, 6, 1.0, 0.5, 107),
    ((-60, -12), (60, -53), 4, 14, 4, 5, 1.2, 0.6, 108),
    ((-85, -32.5), (85, -32.5), 6, 12, 5, 5, 0.8, 0.5, 109),
    ((-65, -45), (65, -20), 3, 15, 3, 6, 1.5, 0.8, 110),
]

# (n_targets, R mm, d_helpful mm, d_not_helpful mm, K N/mm, seed).  A not-helpful wall is a millimetre or
# less before its target (0.5–1.1 mm, mean 0.8 mm; thesis Table 3.5: 0.75 mm mean peak penetration of the
# intentional violations): a subject who stops on the target (task_flow.DEFAULT_TARGET_TOL) has pushed about
# that deep.  Helpful walls stay 3–4 mm beyond the target (only overshoots touch them).
_TARGETS = [
    (3, 20, 4, 0.8, 0.5, 201),
    (4, 25, 4, 1.0, 0.8, 202),
    (5, 30, 4, 0.6, 0.3, 203),
    (6, 20, 3, 0.9, 1.0, 204),
    (4, 15, 3, 0.5, 1.5, 205),
    (8, 30, 4, 1.1, 0.5, 206),
    (3, 32, 4, 0.7, 1.2, 207),
    (6, 25, 4, 1.0, 0.3, 208),
    (5, 18, 3, 0.6, 0.8, 209),
    (7, 28, 4, 0.8, 1.0, 210),
]

PATH_DAMPING = 0.5  # N·s/m
TARGET_DAMPING = 0.5  # N·s/m

DEFAULT_PATH_TASKS = [
    PathTaskSpec(
        start=(sx * MM, sy * MM, 0.0),
        end=(ex * MM, ey * MM, 0.0),
        n_middle=nm,
        scale=s * MM,
        n_obstacles=no,
        obstacle_radius=ro * MM,
        tube_radius=r * MM,
        K=k * 1e3,
        D=PATH_DAMPING,
        seed=seed,
    )
    for (sx, sy), (ex, ey), nm, s, no, ro, r, k, seed in _PATHS
]
DEFAULT_TARGET_TASKS = [
    TargetTaskSpec(
        centre=(0.0, CENTRE_Y),
        n_targets=n,
        radius=R * MM,
        d_helpful=dh * MM,
        d_not_helpful=dnh * MM,
        K=k * 1e3,
        D=TARGET_DAMPING,
        seed=seed,
    )
    for n, R, dh, dnh, k, seed in _TARGETS
]
DEFAULT_PROTOCOL: list[PathTaskSpec | TargetTaskSpec] = DEFAULT_PATH_TASKS + DEFAULT_TARGET_TASKS
DEFAULT_TASK_NAMES: list[str] = [
    f"path {i + 1:02d}: {p[4]} obstacles R{p[5]} mm, r {p[6]} mm" for i, p in enumerate(_PATHS)
] + [f"target {i + 1:02d}: {t[0]} targets R{t[1]} mm, K {t[4]} N/mm" for i, t in enumerate(_TARGETS)]

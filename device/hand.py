"""Hand–stylus coupling: the input a mouse or a virtual subject drives (docs/method.md §2).

The subject moves a *hand position* h in the task plane; the hand pulls the tool tip p through a
spring-damper,  F_h = K_h (h − p) − D_h ṗ  (damper to ground: the hand/arm impedance damps the stylus; using
the hand's own velocity would turn 30 Hz mouse steps into force spikes).  The hand force enters the
dynamics as an external J^T F_h and is never saturated (it is the human, not the motors).

Chosen values (assumptions, checked by tests/unit/test_loop.py): K_h = 400 N/m, D_h = 5 N·s/m.  With the
simulated Omni's apparent tip mass 22–78 g (eigen-directions; 35 g along x and y) free motion is damped at ζ ≈ 0.4–0.9, and a push
into a constraint of K = 1.5 N/mm stays stable at 1 kHz (ω·dt ≈ 0.28, semi-implicit Euler is stable < 2).
A steady push settles where K_h (h − p) = K·penetration.

The servo loop (device/loop.py) clamps the hand input to the workspace box, so an absurd input (a mouse far
off the canvas, a virtual subject's bug) cannot pull the tip out with a huge unsaturated hand force, and
treats a NaN/inf hand as released.
"""

from __future__ import annotations

from dataclasses import dataclass

HAND_STIFFNESS = 400.0  # N/m  (ASSUMED)
HAND_DAMPING = 5.0  # N·s/m (ASSUMED)


@dataclass
class HandCoupling:
    """Hand–stylus spring-damper; SimulatedOmni.advance applies F_h = K_h (h − p) − D_h ṗ per sample.

    Parameters
    ----------
    K : float, optional
        Hand stiffness K_h (N/m); default 400.
    D : float, optional
        Hand damping D_h to ground (N·s/m); default 5.
    """

    K: float = HAND_STIFFNESS
    D: float = HAND_DAMPING

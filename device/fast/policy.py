"""The adaptation policies of device/adaptation.py compiled for the kernel (device/fast/kernel.py), and the
packing of a policy object into the kernel's settings.

Only the policy is compiled — the map (element, penetration of step k; decision and p after row k−1) → s —
never the recogniser: the scorer stays the one Python implementation (models/online.py), fed with the
kernel's rows by device/fast/assisted.py.  `policy_scale` does the Python policies' float operations in
their order, so the scales are equal bit for bit (tests/unit/test_fast_policy.py).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from device.adaptation import ModulatePolicy, NoAdaptation, YieldPolicy

# policy kinds of the kernel's C_POLICY slot (0: no assist, the step exactly as without the hook)
P_OFF, P_NONE, P_YIELD, P_MODULATE = 0, 1, 2, 3
KINDS = {NoAdaptation: P_NONE, YieldPolicy: P_YIELD, ModulatePolicy: P_MODULATE}


@njit(cache=True)
def policy_scale(kind, floor, down, up, s, hard, element, pen, decision, p):
    """Scale of one step: YieldPolicy.scale / ModulatePolicy.scale / NoAdaptation.scale.

    Parameters
    ----------
    kind : int
        P_NONE, P_YIELD or P_MODULATE.
    floor, down, up : float
        The floor, and yield's per-step fall (1 − floor)·dt/ramp and rise (1 − floor)·dt/restore.
    s : float
        Yield's scale of the previous step (its state; ignored by the other kinds).
    hard : numpy.ndarray
        int8 mask by element + 1 (`hard_mask`); an element beyond it is soft.
    element : int
        Element of the step (−1 none).
    pen : float
        Penetration of the step, m.
    decision : float
        Decision after the previous row (0 or 1).
    p : float
        Calibrated probability after the previous row.

    Returns
    -------
    float
        The step's scale (for yield also its new state).
    """
    if kind == P_NONE:
        return 1.0
    i = element + 1
    is_hard = i >= 0 and i < hard.shape[0] and hard[i] != 0
    if kind == P_YIELD:
        if is_hard or not pen > 0.0:
            return 1.0
        if decision != 0.0:
            return max(floor, s - down)
        return min(1.0, s + up)
    if is_hard or not p > 0.0:
        return 1.0
    return min(1.0, max(floor, 1.0 - p))


def hard_mask(hard) -> np.ndarray:
    """int8 mask of the hard elements by element + 1 (the kernel's elements are ≥ −1; others never match).

    Parameters
    ----------
    hard : iterable of int
        A policy's `hard` set.

    Returns
    -------
    numpy.ndarray
        Shape (max(hard) + 2,) (at least (1,)), 1 at the hard elements.
    """
    idx = [h + 1 for h in hard if h >= -1]
    mask = np.zeros(max(idx, default=0) + 1, dtype=np.int8)
    mask[idx] = 1
    return mask


def policy_settings(policy) -> tuple[int, float, float, float, float, np.ndarray] | None:
    """(kind, floor, down, up, s, hard mask) of a device/adaptation.py policy, None for any other class.

    Parameters
    ----------
    policy : Policy
        NoAdaptation, YieldPolicy or ModulatePolicy (exactly: a subclass may scale otherwise).

    Returns
    -------
    tuple or None
        The kernel's settings of the policy and yield's current scale (1 for the others).
    """
    kind = KINDS.get(type(policy))
    if kind is None:
        return None
    floor = getattr(policy, "floor", 1.0)
    down, up = (policy._down, policy._up) if kind == P_YIELD else (0.0, 0.0)
    s = policy.s if kind == P_YIELD else 1.0
    return kind, float(floor), float(down), float(up), float(s), hard_mask(policy.hard)

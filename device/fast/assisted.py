"""Running a compiled trial in kernel calls, with an optional adaptive assist (device/adaptation.py
`CompiledAssist`, `compiles`): the policy in the kernel (device/fast/policy.py), the recogniser in Python between calls.

The scale of row k uses the recogniser's (decision, p) after row k−1, and the recogniser can change them
only at a few rows: its `steady_rows()` says how many rows may run on the state it has now (only the last
of them may change it), or 0 — no segment open — up to the first row with a constraint force (the kernel's
I_WATCH stop).  So each kernel call runs such a stretch; its rows are then fed to the assist, each with the
scale the kernel applied (`observe_applied`), and the new (decision, p) written into the kernel's state
before the next call.  Outside contacts the kernel runs whole chunks; inside a segment, stretches of up to
one decision period (35 rows).  The rows and the channels equal the Python loop's (device/loop.py with the
same assist; tests/unit/test_fast_adaptive.py).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from device.adaptation import CompiledAssist, YieldPolicy
from device.contract import N_CHANNELS
from device.fast import kernel as K


def run_rows(
    loop, advance: Callable[[np.ndarray], int], max_steps: int, chunk: int, *, assist: CompiledAssist | None = None
) -> np.ndarray:
    """Run a trial until its flow is done or max_steps samples, in kernel calls of at most `chunk` samples.

    Parameters
    ----------
    loop : FastLoop
        The compiled loop (its state arrays are read and, with an assist, written).
    advance : callable
        `advance(out) -> n`: one kernel call into the rows `out` (FastLoop.run_chunk, or the reactive
        target subject's, which reacts first when due); it may return 0 rows.
    max_steps : int
        Most samples.
    chunk : int
        Most samples per call.
    assist : CompiledAssist, optional
        Its policy runs in the kernel (`FastLoop.use_policy`), its recogniser here; None: no assist.

    Returns
    -------
    numpy.ndarray
        All samples, shape (N, N_CHANNELS).
    """
    out = np.empty((max(int(max_steps), 0), N_CHANNELS))
    pos = 0
    is_, fs = loop.is_, loop.fs
    if assist is not None:
        loop.use_policy(assist.policy)
    while pos < len(out) and not loop.done:
        if assist is None:
            pos += advance(out[pos : pos + chunk])
            continue
        steady = assist.steady_rows()
        is_[K.I_WATCH] = steady == 0
        n = advance(out[pos : pos + (min(chunk, steady) if steady else chunk)])
        for row, s in zip(out[pos : pos + n].tolist(), loop.scale_out[:n].tolist()):
            assist.observe_applied(row, s)
        fs[K.F_DEC], fs[K.F_P] = assist.recogniser_state()
        pos += n
    if assist is not None and isinstance(assist.policy, YieldPolicy):
        assist.policy.s = float(fs[K.F_S])  # the Python policy's state, as after the Python loop
    return out[:pos]

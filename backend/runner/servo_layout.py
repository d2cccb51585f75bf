"""The servo process's shared memory: one float64 record, declared once (backend/runner/servo_process.py).

The array's layout is the structured dtype LAYOUT (one named float64 per field; SLOT gives each field's
index): the inputs (the hand sample under its own seqlock `hand_lock`, `select`, `stop` = status code),
`seq` (the output seqlock counter, odd while the servo process writes; readers retry until they see the
same even count twice), `ready` (0 starting, WARM, RUNNING, ENDED) and the outputs: the latest state every
PUBLISH_EVERY samples, the real-time figures (the loop's and the trial's input health) every
FIGURES_EVERY samples, the job's end.  Status codes 1, 2, 3 stand for STATUSES.
"""

from __future__ import annotations

import numpy as np

IN_FIELDS = ("hand_lock", "hand_x", "hand_y", "hand_seq", "hand_client_t", "select", "stop")
STATE_FIELDS = (
    "t",
    "x",
    "y",
    "z",
    "hx",
    "hy",
    "fx",
    "fy",
    "f",
    "penetration",
    "xeq_x",
    "xeq_y",
    "fbx",
    "fby",
    "fbz",
    "saturated",
    "lag",
    "steps",
    "phase",
    "element",
    "active_target",
    "hold",
    "done",
    "ack_seq",
    "ack_client_t",
)  # published every PUBLISH_EVERY samples, in this order
LOOP_FIGURES = (
    "samples",
    "misses",
    "m",
    "q",
    "dt_real",
    "lag_p99",
    "lag_max",
    "lag_max_t",
    "step_p50",
    "step_p99",
    "step_max",
    "rt_scheduled",
)
# the trial's input health as the servo process itself measures it (input_health.GuardedHand.live), live
INPUT_FIGURES = ("in_rate_median", "in_rate_p5", "in_gap_max", "in_holds", "in_jumps")
# the trial's write path (chunk_writer.ChunkWriter): samples not yet stored, how long the store has kept the
# oldest write waiting (s), samples lost, samples that went through the spill file, the disk full (1.0)
STORE_FIGURES = ("st_backlog", "st_wait", "st_lost", "st_spilled", "st_full")
FIGURE_FIELDS = (*LOOP_FIGURES, *INPUT_FIGURES, *STORE_FIGURES)
# an adaptive trial's recogniser after the latest sample (models/replay.py AdaptiveAssist.latest, then Γ),
# published with the state; NaN in other trials
ADAPTIVE_FIELDS = ("a_score", "a_decision", "a_scale", "a_p", "a_gamma")
OUT_FIELDS = (*STATE_FIELDS, *FIGURE_FIELDS, *ADAPTIVE_FIELDS, "failed", "written", "write_failed", "final_status")
# seq: output seqlock counter (odd while the servo process writes); ready: 0 starting, 0.5 warm and waiting
# for a job, 1 loop running, 2 ended
SLOT_NAMES: tuple[str, ...] = (*IN_FIELDS, "seq", "ready", *OUT_FIELDS)
LAYOUT = np.dtype([(name, np.float64) for name in SLOT_NAMES])
_OFFSETS = LAYOUT.fields
assert _OFFSETS is not None  # a structured dtype has its fields (numpy types them Optional)
SLOT: dict[str, int] = {name: _OFFSETS[name][1] // 8 for name in SLOT_NAMES}  # float64 index
IN = {n: SLOT[n] for n in IN_FIELDS}
OUT = {n: SLOT[n] for n in OUT_FIELDS}
SEQ, READY, OUT0 = SLOT["seq"], SLOT["ready"], SLOT[OUT_FIELDS[0]]
SHARED_LEN = len(SLOT_NAMES)
N_STATE = len(STATE_FIELDS)
HAND_LOCK, HAND_X, HAND_Y, HAND_SEQ, HAND_CLIENT_T = (SLOT[n] for n in IN_FIELDS[:5])
assert SLOT[STATE_FIELDS[-1]] == OUT0 + N_STATE - 1 and LAYOUT.itemsize == 8 * SHARED_LEN
PUBLISH_EVERY = 5  # samples between state publications (5 ms)
FIGURES_EVERY = 200  # samples between real-time-figure publications (0.2 s)
WARM, RUNNING, ENDED = 0.5, 1.0, 2.0
STATUSES = ("completed", "interrupted", "aborted")  # stop / final_status codes 1, 2, 3
MAX_TRACEBACK = 32_000  # characters of a child traceback carried to the parent


def status_code(status: str) -> float:
    return float(STATUSES.index(status) + 1)


def status_name(code: float) -> str | None:
    return STATUSES[int(code) - 1] if code == code and 1 <= code <= len(STATUSES) else None

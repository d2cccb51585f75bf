"""The recording contract (docs/contracts.md), declared once: every module and, through GET /api/contract,
every page takes these facts from here.

* the servo sample period T = 1 ms (1 kHz) and the stored chunk size (250 samples = 250 ms);
* the recorded channels in column order, each with its SI unit (one float64 row per servo sample);
* the task kinds, the task-flow phase codes recorded in the `phase` channel, the session states of the
  runner's state machine — as enums, so code decides by type and value, never by a spelled-out string;
* the name of the default protocol.

Plain data only (no numpy, no I/O): cheap to import anywhere, including the 1 kHz servo process.
"""

from __future__ import annotations

from enum import IntEnum, StrEnum
from typing import NamedTuple

FS = 1000.0  # Hz, servo sampling rate (1 kHz)
T = 1.0 / FS  # s, servo sample period (== 1e-3 exactly in float64)
CHUNK_SAMPLES = 250  # samples per stored chunk (250 ms: a kill -9 loses < ~0.5 s)
DEFAULT_PROTOCOL_NAME = "thesis-default"


class Sample(NamedTuple):
    """One servo sample: the recorded channels in column order, one float64 each (the row the Python loop
    records and the compiled kernel writes by `COL`).  The order and the names are declared here once;
    `UNITS` gives each channel its SI unit."""

    t_sim: float
    t_cpu: float
    q0: float
    q1: float
    q2: float
    x: float
    y: float
    z: float
    vx: float
    vy: float
    vz: float
    hx: float
    hy: float
    hz: float
    fx: float
    fy: float
    fz: float
    fbx: float
    fby: float
    fbz: float
    tau_cmd0: float
    tau_cmd1: float
    tau_cmd2: float
    tau0: float
    tau1: float
    tau2: float
    saturated: float
    penetration: float
    element: float
    xeq_x: float
    xeq_y: float
    intent: float
    phase: float


UNITS: dict[str, str] = {
    "t_sim": "s",
    "t_cpu": "s",
    "q0": "rad",
    "q1": "rad",
    "q2": "rad",
    "x": "m",
    "y": "m",
    "z": "m",
    "vx": "m/s",
    "vy": "m/s",
    "vz": "m/s",
    "hx": "m",
    "hy": "m",
    "hz": "m",
    "fx": "N",
    "fy": "N",
    "fz": "N",
    "fbx": "N",
    "fby": "N",
    "fbz": "N",
    "tau_cmd0": "N·m",
    "tau_cmd1": "N·m",
    "tau_cmd2": "N·m",
    "tau0": "N·m",
    "tau1": "N·m",
    "tau2": "N·m",
    "saturated": "1",
    "penetration": "m",
    "element": "1",
    "xeq_x": "m",
    "xeq_y": "m",
    "intent": "1",
    "phase": "1",
}
if set(UNITS) != set(Sample._fields):  # pragma: no cover - a channel added to one and not the other
    raise ImportError(f"device.contract: UNITS and Sample differ: {set(UNITS) ^ set(Sample._fields)}")
CHANNELS: tuple[tuple[str, str], ...] = tuple((name, UNITS[name]) for name in Sample._fields)
CHANNEL_NAMES: tuple[str, ...] = tuple(name for name, _ in CHANNELS)
N_CHANNELS = len(CHANNELS)
COL: dict[str, int] = {name: i for i, name in enumerate(CHANNEL_NAMES)}


class TaskKind(StrEnum):
    """The two task designs (thesis §2.2.1.1); the value is what the store and the API carry."""

    PATH = "path"  # path-following
    TARGET = "target"  # target-reaching


TASK_KINDS: frozenset[str] = frozenset(k.value for k in TaskKind)


class Phase(IntEnum):
    """Task-flow phase codes (device/task_flow.py), recorded in the `phase` channel."""

    NONE = 0  # no flow (free demo)
    START = 1  # path: bring the pointer to the chosen start end
    FOLLOW = 2  # path: guidance constraint enforced
    CENTRE = 3  # target: go to the centre
    REACH = 4  # target: reach the active target
    HOLD = 5  # target: hold on it
    RETURN = 6  # target: back to the centre
    DONE = 7

    @property
    def label(self) -> str:
        return self.name.lower()


class SessionState(StrEnum):
    """States of a running session (backend/runner/live_session.py)."""

    WAITING = "waiting"  # the operator has not started it
    INSTRUCTIONS = "instructions"  # before each trial
    CHOOSE_START = "choose_start"  # path-following: the subject clicks either end
    TO_START = "to_start"  # the subject brings the hand to the start pose; nothing is recorded yet
    RUNNING = "running"  # a trial runs
    REST = "rest"  # between the blocks
    PAUSED = "paused"  # by the operator
    COMPLETED = "completed"
    ABORTED = "aborted"
    REVOKED = "revoked"  # its link was revoked: nothing more runs


def phase_label(code: int) -> str:
    """The label of a recorded phase code ("reach"), or the code as text if it is no Phase."""
    try:
        return Phase(code).label
    except ValueError:
        return str(code)


def contract_dict() -> dict:
    """The contract as JSON-ready data (served by GET /api/contract)."""
    return {
        "T": T,
        "fs": FS,
        "chunk_samples": CHUNK_SAMPLES,
        "default_protocol": DEFAULT_PROTOCOL_NAME,
        "channels": [{"name": n, "unit": u} for n, u in CHANNELS],
        "task_kinds": {k.name: k.value for k in TaskKind},
        "phases": {p.name: int(p) for p in Phase},
        "session_states": {s.name: s.value for s in SessionState},
    }

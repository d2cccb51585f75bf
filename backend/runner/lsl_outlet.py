"""The LSL outlet of a live session (docs/interchange.md "Live to LSL"): off by default, ACLAB_LSL=1 turns it
on (backend/runner/lsl_link.py configures liblsl: loopback only unless ACLAB_LSL_SCOPE says otherwise).

Two streams per live session, made when the session goes live (so LabRecorder can connect before the first
trial and keeps one stream across the session's trials):
  * `aclab-session-<id>` (type "Haptics", 1000 Hz nominal, double64, source id `aclab-<port>-session-<id>`):
    one sample per servo sample, the channels CHANNELS — each with label, unit and type in the stream's
    `desc/channels/channel`; the recogniser's score, decision, scale and p are NaN outside adaptive items;
  * `aclab-session-<id>-markers` (type "Markers", irregular, string): one JSON object per event —
    trial_start (trial id, task, kind, protocol position, adaptive), phase (each change of the `phase`
    channel, with its name), decision (each change of the recogniser's decision, with the score),
    trial_end (status, samples, chunks the servo process dropped for LSL — 0 unless the server stalled).
The samples come from the servo process (backend/runner/lsl_forward.py: chunks, off its critical path)
over its stream pipe; a thread here pushes them.  Each sample is stamped with the instant the servo
computed it, in LSL's clock: t0_cpu + t_cpu + (local_clock − perf_counter), the two clocks compared once
here (both CLOCK_MONOTONIC on Linux, so the difference is constant and system-wide).  A reader gets each
sample within a chunk (≤ 250 ms) plus transport.
"""

from __future__ import annotations

import json
import logging
import threading
import time
from os import getpid

import numpy as np

from backend.config import export_env
from backend.runner import lsl_link
from backend.runner.lsl_forward import ASSIST_ORDER, unframe
from device.contract import CHANNELS, COL, FS, N_CHANNELS, phase_label

log = logging.getLogger("aclab.lsl")

SAMPLE_CHANNELS = ("t_sim", "x", "y", "z", "hx", "hy", "fx", "fy", "penetration", "element", "phase")
ADAPTIVE_CHANNELS = ASSIST_ORDER  # score, decision, scale, p
KIND = {"t_sim": "time", "x": "position", "y": "position", "z": "position", "hx": "hand", "hy": "hand",
        "fx": "force", "fy": "force", "penetration": "depth", "element": "code", "phase": "code"}  # fmt: skip
UNITS = dict(CHANNELS)
LABELS = [(n, UNITS[n], KIND[n]) for n in SAMPLE_CHANNELS] + [(n, "1", "recogniser") for n in ADAPTIVE_CHANNELS]
_COLS = [COL[n] for n in SAMPLE_CHANNELS]


def haptics_info(pylsl, name: str, source: str, meta: dict):
    """The StreamInfo of a samples stream: LABELS with label, unit and type, and `meta` under desc/aclab."""
    info = pylsl.StreamInfo(name, "Haptics", len(LABELS), FS, pylsl.cf_double64, source)
    chans = info.desc().append_child("channels")
    for label, unit, kind in LABELS:
        ch = chans.append_child("channel")
        ch.append_child_value("label", label)
        ch.append_child_value("unit", unit)
        ch.append_child_value("type", kind)
    aclab = info.desc().append_child("aclab")
    for k, v in meta.items():
        aclab.append_child_value(k, str(v))
    return info


class SessionOutlet:
    """The two LSL streams of one live session; `follow(stream, trial)` streams one trial into them."""

    def __init__(self, settings, session_id: int, subject_code: str, protocol: str):
        lsl_link.configure(settings)  # before liblsl's first call in this process
        import pylsl

        self.pylsl = pylsl
        self.name = f"aclab-session-{session_id}"
        source = f"aclab-{settings.port}-session-{session_id}"
        meta = {"session_id": session_id, "subject_code": subject_code, "protocol": protocol}
        info = haptics_info(pylsl, self.name, source, meta)
        self.samples = pylsl.StreamOutlet(info, max_buffered=60)
        minfo = pylsl.StreamInfo(
            self.name + "-markers", "Markers", 1, pylsl.IRREGULAR_RATE, pylsl.cf_string, source + "-m"
        )
        self.markers = pylsl.StreamOutlet(minfo, max_buffered=60)
        self.offset = pylsl.local_clock() - time.perf_counter()
        self._lock = threading.Lock()
        self.threads: list[threading.Thread] = []

    def follow(self, stream, trial: dict) -> threading.Thread:
        """Read one trial's chunks from its servo process's stream pipe in a thread and push them."""
        t = threading.Thread(target=self._follow, args=(stream, trial), name=f"{self.name}-lsl", daemon=True)
        t.start()
        self.threads.append(t)
        return t

    def _marker(self, ts: float, event: str, **fields) -> None:
        self.markers.push_sample([json.dumps({"event": event, **fields})], ts)

    def _follow(self, stream, trial: dict) -> None:
        state = {"phase": None, "decision": 0, "started": False, "n": 0}
        pending: list[tuple[float, np.ndarray]] = []
        try:
            while True:
                data = stream.recv_bytes()
                kind, t0, item = unframe(data, N_CHANNELS if data[:1] == b"s" else len(ADAPTIVE_CHANNELS))
                if kind == b"e":
                    for t0, chunk in pending:  # an adaptive trial's last rows without the recogniser's
                        self._push(t0, chunk, None, trial, state)
                    self._marker(self.pylsl.local_clock(), "trial_end", trial_id=trial["trial_id"],
                                 status=item["status"], samples=state["n"], dropped_chunks=item["dropped"])  # fmt: skip
                    return
                assert isinstance(item, np.ndarray)  # a chunk frame (unframe): rows, not the end's dict
                if kind == b"s" and not trial.get("adaptive"):
                    self._push(t0, item, None, trial, state)
                elif kind == b"s":
                    pending.append((t0, item))
                elif pending:
                    self._push(*pending.pop(0), item, trial, state)
        except (EOFError, OSError):  # the servo process ended without its last message (killed)
            self._marker(
                self.pylsl.local_clock(), "trial_end", trial_id=trial["trial_id"], status="lost", samples=state["n"]
            )
        except Exception:  # noqa: BLE001 — the stream is a copy for others: log it, the trial goes on
            log.exception("LSL outlet %s: trial %s", self.name, trial.get("trial_id"))
        finally:
            stream.close()

    def _push(self, t0: float, chunk: np.ndarray, assist: np.ndarray | None, trial: dict, state: dict) -> None:
        ts = t0 + chunk[:, COL["t_cpu"]] + self.offset
        n = len(chunk)
        extra = np.full((n, len(ADAPTIVE_CHANNELS)), np.nan) if assist is None else assist
        with self._lock:  # one trial at a time per session; the lock only orders markers and samples
            if not state["started"]:
                state["started"] = True
                self._marker(float(ts[0]), "trial_start", **trial)
            phase = chunk[:, COL["phase"]]
            first = state["phase"] is None or phase[0] != state["phase"]
            for k in np.flatnonzero(np.r_[first, phase[1:] != phase[:-1]]):
                self._marker(
                    float(ts[k]), "phase", phase=phase_label(int(phase[k])), t_sim=float(chunk[k, COL["t_sim"]])
                )
            state["phase"] = phase[-1]
            if assist is not None:
                dec = extra[:, 1]
                for k in np.flatnonzero(np.diff(np.r_[state["decision"], dec]) != 0):
                    self._marker(float(ts[k]), "decision", decision=int(dec[k]), score=float(extra[k, 0]),
                                 t_sim=float(chunk[k, 0]))  # fmt: skip
                state["decision"] = dec[-1]
            self.samples.push_chunk(np.ascontiguousarray(np.column_stack([chunk[:, _COLS], extra])), ts.tolist())
            state["n"] += n

    def close(self, timeout: float = 5.0) -> None:
        for t in self.threads:
            t.join(timeout)
        self.samples = self.markers = None  # liblsl destroys the outlets with their last reference


class CohortOutlet:
    """The LSL streams of a virtual cohort job (ACLAB_LSL=1), made when the job starts: `aclab-virtual` (the
    channels of a session's stream; source id `aclab-<port>-virtual-<job process id>`) and
    `aclab-virtual-markers` (trial_start with the trial id, cohort, subject and task kind; phase; trial_end).
    Virtual trials run faster than real time, so each stored trial is pushed at once, its samples stamped on a
    virtual timeline: trial k starts at start_k = max(now, end of trial k−1 + GAP_S) in LSL's clock and sample i
    is at start_k + t_sim_i (exactly 1 ms apart) — the simulation's own time, not the moments of computing.
    The first push waits up to FIRST_WAIT_S for a reader (LabRecorder) to connect to the samples, then as long
    for it to connect to the markers (an LSL outlet delivers nothing pushed before a reader connected)."""

    GAP_S = 1.0
    FIRST_WAIT_S = 5.0

    def __init__(self, lsl: dict):
        export_env("LSLAPICFG", lsl["config"])  # this job process's liblsl, before its first call
        import pylsl

        self.pylsl = pylsl
        source = f"aclab-{lsl['port']}-virtual-{getpid()}"
        info = haptics_info(pylsl, "aclab-virtual", source, {"source": "virtual cohorts"})
        self.samples = pylsl.StreamOutlet(info, max_buffered=600)
        minfo = pylsl.StreamInfo(
            "aclab-virtual-markers", "Markers", 1, pylsl.IRREGULAR_RATE, pylsl.cf_string, source + "-m"
        )
        self.markers = pylsl.StreamOutlet(minfo, max_buffered=600)
        self.end = -float("inf")

    def push_trial(self, trial_id: int, samples: np.ndarray, trial: dict) -> None:
        if self.end == -float("inf"):  # a marker pushed before its reader connects is never delivered
            if self.samples.wait_for_consumers(self.FIRST_WAIT_S):
                self.markers.wait_for_consumers(self.FIRST_WAIT_S)
        start = max(self.pylsl.local_clock(), self.end + self.GAP_S)
        ts = start + samples[:, COL["t_sim"]]
        marker = [json.dumps({"event": "trial_start", "trial_id": trial_id, **trial})]
        self.markers.push_sample(marker, float(ts[0]))
        phase = samples[:, COL["phase"]]
        for k in np.flatnonzero(np.r_[True, phase[1:] != phase[:-1]]):
            self.markers.push_sample(
                [json.dumps({"event": "phase", "phase": phase_label(int(phase[k]))})], float(ts[k])
            )
        values = np.column_stack([samples[:, _COLS], np.full((len(samples), len(ADAPTIVE_CHANNELS)), np.nan)])
        for lo in range(0, len(values), 1000):
            self.samples.push_chunk(np.ascontiguousarray(values[lo : lo + 1000]), ts[lo : lo + 1000].tolist())
        end = json.dumps(
            {"event": "trial_end", "trial_id": trial_id, "status": trial.get("status"), "samples": len(samples)}
        )
        self.markers.push_sample([end], float(ts[-1]))
        self.end = float(ts[-1])

    def close(self, linger_s: float = 2.0) -> None:
        """Keep the outlets a moment so connected readers get the last chunks, then drop them."""
        deadline = time.monotonic() + linger_s
        while time.monotonic() < deadline and self.samples.have_consumers():
            time.sleep(0.1)
        self.samples = self.markers = None

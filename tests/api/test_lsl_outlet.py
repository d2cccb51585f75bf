"""The LSL outlet of live trials (issue 30 §1) on a real server with ACLAB_LSL=1: an inlet on loopback (LSL
discovery confined to this machine by the same liblsl configuration the server writes) receives every
servo sample of a mouse trial with its channel metadata, values equal to the stored samples bit for bit,
timestamps at the servo's own instants (1 kHz), and the trial's events as markers.  Off by default."""

from __future__ import annotations

import asyncio
import json
import os
import threading
import time

import numpy as np
import pytest
from sqlalchemy import select

from backend.db.engine import Database
from backend.db.models import Trial
from backend.db.samples import read_samples
from backend.runner.lsl_link import config_file
from backend.runner.lsl_outlet import ADAPTIVE_CHANNELS, SAMPLE_CHANNELS
from device.contract import CHANNELS, COL, Phase
from tests.api.adaptive_fixtures import adaptive_models, drive_pointer
from tests.api.test_runner_api import cookie_header, subject_client
from tests.api.test_runner_fixtures import make_session
from tests.support import live_server, operator_client

pytestmark = pytest.mark.slow


def weaving_hand(t: float) -> tuple[float, float]:
    """Along the tube (y = −30 mm) for 0.5 s, then 6 mm off its axis for 1 s (bench/bench_adaptive_live.py)."""
    x = -0.018 + 0.004 * ((t / 6.0) % 1.0)
    return (x, -0.030) if t % 1.5 < 0.5 else (x, -0.024)


@pytest.fixture(scope="module")
def lsl_server(tmp_path_factory):
    data = tmp_path_factory.mktemp("lsl")
    os.environ["LSLAPICFG"] = config_file(data, "machine")  # this process's liblsl: loopback only, too
    with live_server(data, extra_env={"ACLAB_LSL": "1", "LSLAPICFG": os.environ["LSLAPICFG"]}) as srv:
        yield srv


class Puller:
    """An inlet's samples and a marker inlet's events, pulled in a thread until the trial_end marker."""

    def __init__(self, pylsl, name: str, until_ends: int = 1, wait_s: float = 20):
        self.until_ends = until_ends
        found = pylsl.resolve_byprop("name", name, timeout=wait_s)
        marks = pylsl.resolve_byprop("name", name + "-markers", timeout=wait_s)
        assert found and marks, f"no LSL stream {name!r} on loopback"
        self.inlet = pylsl.StreamInlet(found[0], max_buflen=60, recover=False)
        self.minlet = pylsl.StreamInlet(marks[0], max_buflen=60, recover=False)
        self.info = self.inlet.info(timeout=10)
        self.inlet.open_stream(timeout=10)
        self.minlet.open_stream(timeout=10)
        self.values, self.stamps, self.markers, self.arrivals = [], [], [], []
        self._t = threading.Thread(target=self._run, daemon=True)
        self._t.start()

    def _run(self):
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            try:
                d, ts = self.inlet.pull_chunk(timeout=0.2, max_samples=5000)
            except Exception:  # noqa: BLE001 — pylsl's LostError: the outlet is gone, every sample is in
                self._drain_markers()  # what the marker inlet still holds (a busy machine pulls late)
                return
            if ts:
                self.values.extend(d)
                self.stamps.extend(ts)
                self.arrivals.append((len(self.stamps), time.perf_counter()))
            m, mts = self.minlet.pull_chunk(timeout=0.0)
            self.markers.extend((json.loads(x[0]), t) for x, t in zip(m, mts))
            if sum(x["event"] == "trial_end" for x, _ in self.markers) >= self.until_ends and not ts:
                return

    def _drain_markers(self):
        while True:
            try:
                m, mts = self.minlet.pull_chunk(timeout=0.5)
            except Exception:  # noqa: BLE001 — LostError once its buffer is empty
                return
            if not m:
                return
            self.markers.extend((json.loads(x[0]), t) for x, t in zip(m, mts))

    def join(self):
        self._t.join(150)


def _live(srv, hand, seconds: float, adaptive: dict | None = None):
    """A one-path-item session (optionally adaptive), its LSL streams resolved and connected once the
    session is live — before the trial, as LabRecorder would be — then a trial driven by hand(t) for
    `seconds`; returns (puller, trial id, stored status)."""
    import pylsl

    with operator_client(srv.base_url) as op:
        sess = make_session(op, kinds=("path",))
        if adaptive is not None:
            r = op.put(f"/api/protocols/{sess['protocol_id']}/items/0/adaptive", json=adaptive)
            assert r.status_code == 200, r.text
        assert op.post(f"/api/sessions/{sess['id']}/start", json={"rest_s": 1}).status_code == 200
        puller = Puller(pylsl, f"aclab-session-{sess['id']}")
        with subject_client(srv.base_url, sess) as subj:
            subj.post(f"/api/s/{sess['token']}/begin")
            r = subj.post(f"/api/s/{sess['token']}/start-end", json={"end": 0})
            assert r.json()["state"] == "running", r.text
            tid = r.json()["trial_id"]
            asyncio.run(drive_pointer(srv.base_url, sess, cookie_header(subj), hand, seconds))
        deadline = time.monotonic() + 30
        while op.get(f"/api/runner/sessions/{sess['id']}").json()["state"] == "running":
            assert time.monotonic() < deadline
            time.sleep(0.1)
        puller.join()
        status = op.get(f"/api/trials/{tid}").json()["status"]
        op.post(f"/api/sessions/{sess['id']}/abort")
    return puller, tid, status, sess["id"]


def test_a_live_trial_streams_every_sample_with_metadata_timestamps_and_markers(lsl_server):
    import pylsl

    puller, tid, status, sid = _live(lsl_server, lambda t: (-0.02 + 0.002 * (t % 5), -0.03), 3.0)
    info = puller.info
    assert info.nominal_srate() == 1000 and info.channel_format() == pylsl.cf_double64 and info.type() == "Haptics"
    ch = info.desc().child("channels").child("channel")
    labels = []
    while not ch.empty():
        labels.append((ch.child_value("label"), ch.child_value("unit"), ch.child_value("type")))
        ch = ch.next_sibling()
    units = dict(CHANNELS)
    assert [(lab, u) for lab, u, _ in labels] == [(n, units[n]) for n in SAMPLE_CHANNELS] + [
        (n, "1") for n in ADAPTIVE_CHANNELS
    ]
    assert info.desc().child("aclab").child_value("session_id") == str(sid)
    stored = read_samples(lsl_server.database_url, tid)
    got = np.array(puller.values)
    assert len(got) == len(stored) > 2000, (len(got), len(stored))  # every sample, none lost or added
    want = stored[:, [COL[n] for n in SAMPLE_CHANNELS]]
    k = len(SAMPLE_CHANNELS)
    assert np.array_equal(got[:, :k].view(np.uint64), want.view(np.uint64))  # the stored values, bit for bit
    assert np.isnan(got[:, k:]).all()  # no recogniser in a fixed item
    ts = np.array(puller.stamps)
    # stamped at the servo's own instants: the stamps' steps are the recorded t_cpu steps (the LSL clock and
    # perf_counter are both CLOCK_MONOTONIC here), and the rate over the trial is 1 kHz
    np.testing.assert_allclose(np.diff(ts), np.diff(stored[:, COL["t_cpu"]]), atol=1e-9)
    assert abs((len(ts) - 1) / (ts[-1] - ts[0]) - 1000) < 10
    # and in the reader's clock: every sample arrived after it was made, within a chunk (250 ms) + slack
    first_arrival = puller.arrivals[0][1] + pylsl.local_clock() - time.perf_counter()
    assert ts[0] < first_arrival < ts[0] + 2.0
    events = [m for m, _ in puller.markers]
    assert events[0]["event"] == "trial_start" and events[0]["trial_id"] == tid and events[0]["kind"] == "path"
    assert events[-1] == {"event": "trial_end", "trial_id": tid, "status": status, "samples": len(stored),
                          "dropped_chunks": 0}  # fmt: skip
    phases = [m["phase"] for m in events if m["event"] == "phase"]
    code = stored[:, COL["phase"]]
    changes = [int(code[0])] + [int(c) for p, c in zip(code[:-1], code[1:]) if c != p]
    assert phases == [Phase(c).label for c in changes]
    start_ts = dict((m["event"], t) for m, t in puller.markers)["trial_start"]
    assert start_ts == ts[0]


def test_an_adaptive_trial_streams_the_recogniser_equal_to_its_stored_channels(lsl_server):
    """An adaptive item (force baseline, yield): the score, decision, scale and p channels equal the trial's
    stored channels (GET /api/trials/{id}/adaptive) sample for sample, and each decision change is a marker."""
    models = adaptive_models(lsl_server.database_url)
    body = {"model_id": models["path"], "sp": 0.9, "policy": "yield", "policy_params": {"floor": 0.2, "ramp": 0.05}}
    puller, tid, _, _ = _live(lsl_server, weaving_hand, 4.0, adaptive=body)
    with operator_client(lsl_server.base_url) as op:
        stored = op.get(f"/api/trials/{tid}/adaptive").json()
    got = np.array(puller.values)
    k = len(SAMPLE_CHANNELS)
    assert len(got) == stored["n"] > 2000
    for j, name in enumerate(ADAPTIVE_CHANNELS):
        want = np.array([np.nan if v is None else v for v in stored["channels"][name]], dtype=float)
        assert np.array_equal(got[:, k + j], want, equal_nan=True), name
    decisions = [m for m, _ in puller.markers if m["event"] == "decision"]
    dec = got[:, k + 1]
    assert decisions and len(decisions) == int((np.diff(np.r_[0.0, dec]) != 0).sum())
    assert decisions[0]["decision"] == 1


def test_a_virtual_cohort_streams_each_stored_trial_on_a_1_khz_timeline(lsl_server):
    """POST /api/simulate with ACLAB_LSL=1: the job's `aclab-virtual` stream carries every stored trial's
    samples (bit for bit) stamped start_k + t_sim (1 ms apart, trials back to back with a gap), and markers
    name each trial."""
    import pylsl

    with operator_client(lsl_server.base_url) as op:
        sess = make_session(op, kinds=("path", "target"))  # its protocol: two tasks
        r = op.post("/api/simulate", json={"subjects": 1, "seed": 4, "protocol_id": sess["protocol_id"], "workers": 1})
        assert r.status_code == 202, r.text
        puller = Puller(pylsl, "aclab-virtual", until_ends=2, wait_s=90)  # the job's process starts first
        job = r.json()["job"]
        deadline = time.monotonic() + 300
        while (st := op.get(f"/api/simulate/{job}").json())["status"] in ("queued", "running"):
            assert time.monotonic() < deadline
            time.sleep(0.5)
        assert st["status"] == "done", st
        puller.join()
        cohort = st["result"]["cohort_id"]
    starts = [m for m, _ in puller.markers if m["event"] == "trial_start"]
    ids = [m["trial_id"] for m in starts]
    with Database(lsl_server.database_url).session() as s:
        assert ids == list(s.scalars(select(Trial.id).where(Trial.cohort_id == cohort).order_by(Trial.id)))
    stored = [read_samples(lsl_server.database_url, i) for i in ids]
    got, ts = np.array(puller.values), np.array(puller.stamps)
    k = len(SAMPLE_CHANNELS)
    assert len(got) == sum(len(a) for a in stored)
    want = np.vstack([a[:, [COL[n] for n in SAMPLE_CHANNELS]] for a in stored])
    assert np.array_equal(got[:, :k].view(np.uint64), want.view(np.uint64))
    n0 = len(stored[0])
    np.testing.assert_allclose(np.diff(ts[:n0]), 1e-3, atol=1e-9)  # the simulation's time, 1 kHz
    assert ts[n0] - ts[n0 - 1] >= 1.0  # the next trial after a gap, never overlapping
    assert len(ids) == 2 and {m["kind"] for m in starts} == {"path", "target"} and starts[0]["cohort_id"] == cohort
    assert [m["event"] for m, _ in puller.markers].count("trial_end") == 2


def test_the_outlet_is_off_by_default_and_confined_to_loopback(tmp_path):
    from backend.config import get_settings
    from backend.runner.lsl_link import job

    settings = get_settings(data_dir=tmp_path)
    assert settings.lsl is False and settings.lsl_scope == "machine"
    assert job(settings) is None
    on = get_settings(data_dir=tmp_path, lsl=True)
    assert job(on) == {"forward": True}
    text = open(config_file(tmp_path, on.lsl_scope)).read()
    assert "ResolveScope = machine" in text and "MachineAddresses = {127.0.0.1}" in text and "IPv6 = disable" in text

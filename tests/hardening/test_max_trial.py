"""ACLAB_MAX_TRIAL_S: a live trial that runs past the cap is ended as aborted, its samples kept with the
reason, and the session goes back to the same task's instructions; a bad value stops the start."""

from __future__ import annotations

import io
import os
import subprocess
import sys
import time

import numpy as np
import pytest

from tests.hardening.live import PointerDriver, start_live_trial
from tests.support import ROOT, live_server, operator_client

CAP_S = 1.5


@pytest.fixture(scope="module")
def capped(tmp_path_factory):
    with live_server(tmp_path_factory.mktemp("aclab-cap"), {"ACLAB_MAX_TRIAL_S": str(CAP_S)}) as proc:
        yield proc


def test_a_mouse_trial_past_the_cap_ends_as_aborted_with_its_samples_and_the_reason(capped):
    base = capped.base_url
    with operator_client(base) as op:
        live = start_live_trial(base, op)
        sid, trial_id = live["sess"]["id"], live["trial_id"]
        t0 = time.monotonic()
        with PointerDriver(base, live) as drv:  # keeps moving, far from the path's end: never completes
            while time.monotonic() - t0 < 20:
                st = op.get(f"/api/runner/sessions/{sid}").json()
                if st["state"] != "running":
                    break
                time.sleep(0.05)
        assert drv.error is None and drv.sent > 50
        assert st["state"] == "instructions" and st["progress"]["index"] == 0, st  # the same task, to re-run
        assert st["last_trial"]["id"] == trial_id and st["last_trial"]["status"] == "aborted"
        tr = op.get(f"/api/trials/{trial_id}").json()
        assert tr["status"] == "aborted" and tr["params"]["end_reason"] == "max trial length (1.5 s)"
        assert 1400 <= tr["n_samples"] <= 1700, tr["n_samples"]  # 1.5 s at 1 kHz, monitor at 50 Hz
        x = np.load(io.BytesIO(op.get(f"/api/trials/{trial_id}/samples.npz").content))["samples"]
        assert len(x) == tr["n_samples"]  # every sample stored
        live["subject"].close()


@pytest.mark.parametrize("value", ["0", "-3", "forever"])
def test_the_server_refuses_to_start_on_a_bad_cap_and_names_it(tmp_path, value):
    env = {k: v for k, v in os.environ.items() if not k.startswith("ACLAB_") and k != "DATABASE_URL"}
    env.update(ACLAB_DATA_DIR=str(tmp_path), ACLAB_MAX_TRIAL_S=value)
    p = subprocess.run(
        [sys.executable, "-m", "backend.cli", "serve"], cwd=ROOT, env=env, capture_output=True, text=True, timeout=120
    )
    assert p.returncode == 2 and f"ACLAB_MAX_TRIAL_S='{value}'" in p.stderr, p.stderr
    assert not (tmp_path / "aclab.db").exists()

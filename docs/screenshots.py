"""The README's screenshot, made anew from a running lab (never edited by hand):

    .venv/bin/python docs/screenshots.py      # writes docs/img/trial.png

It starts `aclab serve` on a temporary store, generates a one-subject virtual cohort (seed 1, preset novice)
through the API, and takes headless Debian Chromium to the page of that cohort's first target-reaching trial:
the force, penetration, tip and hand traces, the tip's path over the task.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from tests.support import chromium_page, live_server, operator_client, operator_login  # noqa: E402

OUT = ROOT / "docs" / "img" / "trial.png"


def main() -> int:
    with tempfile.TemporaryDirectory() as tmp, live_server(Path(tmp), wait_servo=False) as srv:
        base = srv.base_url
        with operator_client(base) as op:
            job = op.post("/api/simulate", json={"subjects": 1, "seed": 1, "preset": "novice"}).json()["job"]
            deadline = time.monotonic() + 600
            while op.get(f"/api/simulate/{job}").json()["status"] in ("queued", "running"):
                if time.monotonic() > deadline:
                    raise SystemExit("the cohort did not finish in 10 min")
                time.sleep(0.5)
            trials = op.get("/api/trials", params={"task_kind": "target"}).json()
            rows = trials["trials"] if isinstance(trials, dict) else trials
            tid = min(t["id"] for t in rows)
        with chromium_page(viewport=(1280, 900)) as page:
            operator_login(page, base)
            page.goto(f"{base}/ui/trial?id={tid}")
            page.wait_for_selector("#task-plot polyline.tip-path")
            page.wait_for_timeout(500)  # the traces' last draw
            OUT.parent.mkdir(parents=True, exist_ok=True)
            page.screenshot(path=str(OUT), full_page=False)
    print(f"written: {OUT.relative_to(ROOT)} (trial {tid})")
    return 0


if __name__ == "__main__":
    sys.exit(main())

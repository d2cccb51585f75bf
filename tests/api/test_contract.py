"""GET /api/contract serves device/contract.py and the camera constants of backend/runner/projection.py; the
subject page takes them from there (no hand copy of states, kinds or camera constants in its script)."""

from __future__ import annotations

import re
from pathlib import Path

import httpx

from backend.runner import projection
from device import contract
from device.contract import CHANNELS, Phase, SessionState, TaskKind
from device.virtual.params import DEFAULT_PRESET, PRESETS
from models import registry

RUNS_TRIALS = False  # the module's server runs no trial (tests/conftest.py `server`)

SUBJECT_JS = Path(__file__).resolve().parents[2] / "frontend" / "static" / "subject.js"
SWEEPS_HTML = Path(__file__).resolve().parents[2] / "frontend" / "pages" / "sweeps.html"
SWEEPS_JS = Path(__file__).resolve().parents[2] / "frontend" / "static" / "sweeps.js"
ANALYSIS_HTML = Path(__file__).resolve().parents[2] / "frontend" / "pages" / "analysis.html"
ANALYSIS_JS = Path(__file__).resolve().parents[2] / "frontend" / "static" / "analysis.js"


def test_contract_endpoint_is_the_contract_module(server):
    r = httpx.get(server.base_url + "/api/contract")  # public: the subject page has no operator
    assert r.status_code == 200
    c = r.json()
    assert [(ch["name"], ch["unit"]) for ch in c["channels"]] == list(CHANNELS)
    assert c["T"] == contract.T == 1e-3 and c["fs"] == 1000.0 and c["chunk_samples"] == 250
    assert c["phases"] == {p.name: p.value for p in Phase} and c["phases"]["HOLD"] == 5
    assert c["session_states"] == {s.name: s.value for s in SessionState}
    assert c["task_kinds"] == {"PATH": "path", "TARGET": "target"} == {k.name: k.value for k in TaskKind}
    assert c["default_protocol"] == contract.DEFAULT_PROTOCOL_NAME
    assert c["camera"] == {
        "distance": projection.CAMERA_DISTANCE,
        "margin": projection.VIEW_MARGIN,
        "start_pick_radius": projection.START_PICK_RADIUS,
    }
    assert c["classifiers"] == {n: registry.label(n) for n in registry.names()}  # every registered one, in words
    assert c["classifiers"]["baseline"] == "force now" and list(c["classifiers"])[:2] == ["baseline", "contact_time"]
    assert c["presets"] == list(PRESETS) and c["default_preset"] == DEFAULT_PRESET
    assert httpx.post(server.base_url + "/api/contract").status_code == 405


def test_the_sweeps_and_analysis_pages_have_no_copy_of_the_presets_or_classifiers():
    """Their boxes come from the API (SweepIn's choices and defaults; the analysis options' defaults) and
    /api/contract (names in words)."""
    for html_file, js_file in ((SWEEPS_HTML, SWEEPS_JS), (ANALYSIS_HTML, ANALYSIS_JS)):
        html, js = html_file.read_text(encoding="utf-8"), js_file.read_text(encoding="utf-8")
        for name in [*PRESETS, *registry.names()]:
            assert f'value="{name}"' not in html and f'"{name}"' not in js, (html_file.name, name)
        assert 'data-choices-for="classifiers"' in html and "/api/contract" in js and "c.data.classifiers" in js
    assert 'data-choices-for="preset"' in SWEEPS_HTML.read_text(encoding="utf-8")


def test_the_subject_page_has_no_copy_of_the_contract():
    js = SUBJECT_JS.read_text(encoding="utf-8")
    code = "\n".join(line.split("//")[0] for line in js.splitlines())  # comments aside
    assert not re.findall(r'\.state\s*[!=]==\s*"', code)  # states come from ST
    assert not re.findall(r'(kind|block)\s*[!=]==\s*"', code)  # kinds come from KIND
    assert "ST = CONTRACT.session_states" in code and "KIND = CONTRACT.task_kinds" in code
    assert not re.search(r"(CAMERA_DISTANCE|VIEW_MARGIN|START_PICK_RADIUS)\s*=", code)  # no own constants
    for name in ("distance", "margin", "start_pick_radius"):
        assert f"CONTRACT.camera.{name}" in code

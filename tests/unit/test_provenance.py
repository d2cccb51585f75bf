"""Every committed output says what produced it: a git revision of this repository, never "+changes" (a tree
with uncommitted edits), and docs/benchmarks.md holds no hand-typed table (every row is rendered)."""

from __future__ import annotations

import json
import re
import subprocess

import pytest

from tests.support import ROOT

OUTPUTS = (
    "bench/results/*",
    "docs/bench/*",
    "docs/calibration/*.json",
    "docs/adaptive/*.md",
    "docs/adaptive/*.json",
    "docs/recognisers/*.json",
)
REVISION = re.compile(r"\bgit[\s:=\"]+([0-9a-f]{7,40}(?:\+changes)?)")
# outputs of other areas that still await a re-run from a clean tree by their owners (see the coordinator's
# list): a file leaves this list as soon as it is clean — the test fails while a listed file is already clean
PENDING: dict[str, str] = {}


# "before" measurements: run on purpose with an older revision's files checked out into the tree (so the
# header says "+changes"); the first line must name that revision, which must be a commit of this repository
BEFORE: dict[str, str] = {"bench/results/bounds_before.txt": "1fee1e2"}


def committed_outputs() -> list[str]:
    out = subprocess.run(
        ["git", "ls-files", *OUTPUTS], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.split()
    return sorted(out)


def revision_of(rel: str) -> str | None:
    """The revision an output names: headline-style JSON's "revision", a "header" string, or the first
    "git REV" of a text output's first lines."""
    text = (ROOT / rel).read_text(encoding="utf-8")
    if rel.endswith(".json"):
        data = json.loads(text)
        if isinstance(data, dict):
            if isinstance(data.get("revision"), str):
                return data["revision"]
            text = str(data.get("header", ""))
    m = REVISION.search("\n".join(text.splitlines()[:5]))
    return m.group(1) if m else None


def _is_commit(rev: str) -> bool:
    shallow = subprocess.run(
        ["git", "rev-parse", "--is-shallow-repository"], cwd=ROOT, capture_output=True, text=True
    ).stdout.strip()
    if shallow == "true":  # a shallow clone may lack old revisions: the name's form is still checked
        return True
    return subprocess.run(["git", "cat-file", "-e", f"{rev}^{{commit}}"], cwd=ROOT).returncode == 0


@pytest.mark.parametrize("rel", committed_outputs())
def test_every_committed_output_names_a_clean_revision(rel):
    rev = revision_of(rel)
    if rel in BEFORE:
        first = (ROOT / rel).read_text(encoding="utf-8").splitlines()[0]
        assert f"git checkout {BEFORE[rel]}" in first and _is_commit(BEFORE[rel]), f"{rel}: {first!r}"
        return
    if rel in PENDING:
        assert rev is None or rev.endswith("+changes"), f"{rel} is clean now: remove it from PENDING"
        pytest.skip(f"awaiting a re-run by its owner: {PENDING[rel]}")
    assert rev is not None, f"{rel}: names no git revision (re-run its bench; the header records it)"
    assert not rev.endswith("+changes"), f"{rel}: produced by a tree with uncommitted changes ({rev}): re-run it"
    assert _is_commit(rev), f"{rel}: {rev} is not a commit of this repository"


def test_revision_reader_refuses_a_dirty_or_missing_revision(tmp_path, monkeypatch):
    """The reader finds a dirty revision and a missing one (so the test above can fail)."""
    import tests.unit.test_provenance as me

    monkeypatch.setattr(me, "ROOT", tmp_path)
    (tmp_path / "a.txt").write_text("$ python bench/x.py   # 2026-01-01T00:00:00Z, git abc1234+changes, 2 CPUs\n")
    (tmp_path / "b.json").write_text(json.dumps({"revision": "abc1234"}))
    (tmp_path / "c.txt").write_text("load before: 11.5 (1 min), 2 CPUs\n")
    assert me.revision_of("a.txt") == "abc1234+changes"
    assert me.revision_of("b.json") == "abc1234" and me.revision_of("c.txt") is None


def test_no_hand_typed_benchmark_table():
    """Every table row of docs/benchmarks.md lies inside a block a script renders from a committed output."""
    text = (ROOT / "docs" / "benchmarks.md").read_text(encoding="utf-8")
    outside = re.sub(r"<!-- BEGIN [^>]*-->.*?<!-- END [^>]*-->", "", text, flags=re.S)
    typed = [line for line in outside.splitlines() if line.lstrip().startswith("|")]
    assert not typed, f"hand-typed table rows in docs/benchmarks.md: {typed[:3]}"

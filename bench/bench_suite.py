"""The test suite's own cost: pytest's wall time, the CPU time of its whole process tree, the slowest tests.

Runs `python -m pytest --durations=0 …` (the whole suite, what `make test` runs, unless test paths or
pytest options are given) as a child process and reports
  * pytest's own wall time (its "in … s" summary) and this script's wall clock around it,
  * the CPU time (user + system) of the pytest process and every descendant it reaped — the servers,
    servo processes, Chromium, PostgreSQL, `aclab` CLIs the tests start (os.wait4's rusage, as
    `/usr/bin/time` reports it), which unlike wall time does not grow with the machine's load,
  * the 1-minute load average sampled every 5 s during the run (min / median / max),
  * the disk the tests' temporary folders take (pytest's basetemp, a fresh folder passed as --basetemp and
    removed afterwards), sampled every 5 s: its high-water mark is what the run needs free beyond .venv,
  * the slowest test phases (pytest's own --durations list), the slowest tests (setup + call + teardown)
    and the most expensive test files.
`--clean` first removes every __pycache__ folder of the work tree (numba's compiled-kernel cache lives
there) and .pytest_cache, as on a clean clone.  `--out FILE` also writes the report to FILE (committed
outputs under bench/results/); the pytest log goes to a temporary file whose path is printed.

    .venv/bin/python bench/bench_suite.py [--clean] [--top 10] [--out bench/results/suite.txt] [-- pytest args]
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bench.header import header  # noqa: E402

DURATION = re.compile(r"^\s*([\d.]+)s (setup|call|teardown)\s+(\S.*?)\s*$")
SUMMARY = re.compile(r"^=* ?(\d+ (?:passed|failed|error|skipped|deselected).*) in ([\d.]+)s(?: \([\d:]+\))?(?: =+)?$")


def _clean() -> int:
    """Remove the work tree's __pycache__ folders (outside .venv) and .pytest_cache; returns how many."""
    gone = 0
    for p in list(ROOT.rglob("__pycache__")):
        if ".venv" not in p.relative_to(ROOT).parts and p.is_dir():
            shutil.rmtree(p, ignore_errors=True)
            gone += 1
    shutil.rmtree(ROOT / ".pytest_cache", ignore_errors=True)
    return gone


def _folder_bytes(folder: Path) -> int:
    total = 0
    for dirpath, _dirs, files in os.walk(folder):
        for name in files:
            try:
                total += os.lstat(os.path.join(dirpath, name)).st_size
            except OSError:  # removed meanwhile
                pass
    return total


def _sample(samples: list[float], disk: list[int], basetemp: Path, stop: threading.Event) -> None:
    while not stop.is_set():
        samples.append(os.getloadavg()[0])
        disk.append(_folder_bytes(basetemp))
        stop.wait(5)


def run(pytest_args: list[str], log: Path) -> tuple[float, float, float, int, list[float], list[int]]:
    """Run pytest as a child; returns (wall s, user CPU s, system CPU s, exit status, load samples, bytes of
    its temporary folders sampled every 5 s)."""
    samples: list[float] = []
    disk: list[int] = []
    basetemp = Path(tempfile.mkdtemp(prefix="aclab-suite-tmp-"))
    stop = threading.Event()
    sampler = threading.Thread(target=_sample, args=(samples, disk, basetemp / "base", stop), daemon=True)
    sampler.start()
    cmd = [sys.executable, "-m", "pytest", "-p", "no:cacheprovider", "--durations=0", f"--basetemp={basetemp}/base"]
    t0 = time.monotonic()
    try:
        with open(log, "wb") as out:
            proc = subprocess.Popen([*cmd, *pytest_args], cwd=ROOT, stdout=out, stderr=subprocess.STDOUT)
            _, status, usage = os.wait4(proc.pid, 0)
        wall = time.monotonic() - t0
        proc.returncode = os.waitstatus_to_exitcode(status)  # reaped by wait4: tell Popen not to wait again
    finally:
        stop.set()
        sampler.join()
        shutil.rmtree(basetemp, ignore_errors=True)
    return wall, usage.ru_utime, usage.ru_stime, proc.returncode, samples, disk


def parse(text: str) -> tuple[list[tuple[float, str, str]], str, float | None]:
    """The --durations lines (seconds, phase, test id), pytest's summary and its own wall time."""
    phases = []
    summary, pytest_wall = "", None
    for line in text.splitlines():
        if m := DURATION.match(line):
            phases.append((float(m[1]), m[2], m[3]))
        elif m := SUMMARY.match(line):
            summary, pytest_wall = m[1], float(m[2])
    return phases, summary, pytest_wall


def report(args: argparse.Namespace, pytest_args: list[str]) -> str:
    lines = [header()]
    if args.clean:
        lines.append(f"clean: removed {_clean()} __pycache__ folders and .pytest_cache first (as on a clean clone)")
    log = Path(tempfile.mkstemp(prefix="aclab-suite-", suffix=".log")[1])
    wall, user, system, code, load, disk = run(pytest_args, log)
    phases, summary, pytest_wall = parse(log.read_text(errors="replace"))
    paths = [a for a in pytest_args if a.startswith("tests")]
    target = " ".join(pytest_args) if paths else " ".join(["the whole suite (testpaths = tests)", *pytest_args])
    lines.append(f"pytest {target}: exit {code}; {summary or 'no summary line'}; log {log}")
    own = f"{pytest_wall:.1f} s ({pytest_wall / 60:.1f} min)" if pytest_wall is not None else "?"
    lines.append(f"pytest's own wall time {own}; wall clock around it {wall:.1f} s")
    lines.append(
        f"CPU of the pytest process tree: {user + system:.1f} s ({(user + system) / 60:.1f} min; "
        f"user {user:.1f} s, system {system:.1f} s)"
    )
    if load:
        lines.append(
            f"load average (1 min) during the run, {len(load)} samples every 5 s on {os.cpu_count()} CPUs: "
            f"min {min(load):.2f}, median {statistics.median(load):.2f}, max {max(load):.2f}"
        )
    if disk:
        lines.append(
            f"disk of the tests' temporary folders, {len(disk)} samples every 5 s: high-water mark "
            f"{max(disk) / 1e6:.0f} MB, {disk[-1] / 1e6:.0f} MB at the end"
        )
    per_test: dict[str, float] = defaultdict(float)
    per_file: dict[str, float] = defaultdict(float)
    for s, _, test in phases:
        per_test[test] += s
        per_file[test.split("::")[0]] += s
    lines.append(f"\nthe {args.top} slowest test phases (pytest --durations):")
    lines += [f"  {s:7.2f} s  {phase:8s} {test}" for s, phase, test in sorted(phases, reverse=True)[: args.top]]
    lines.append(f"\nthe {args.top} slowest tests (setup + call + teardown):")
    lines += [f"  {s:7.2f} s  {t}" for t, s in sorted(per_test.items(), key=lambda kv: -kv[1])[: args.top]]
    lines.append(f"\nthe {args.top} most expensive test files (sum of their phases):")
    lines += [f"  {s:7.2f} s  {f}" for f, s in sorted(per_file.items(), key=lambda kv: -kv[1])[: args.top]]
    lines.append(f"\nsum of all phases {sum(per_test.values()):.1f} s over {len(per_test)} tests")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--clean", action="store_true", help="remove __pycache__ and .pytest_cache first")
    ap.add_argument("--top", type=int, default=10)
    ap.add_argument("--out", type=Path, help="also write the report to this file")
    args, pytest_args = ap.parse_known_args()
    if pytest_args[:1] == ["--"]:
        pytest_args = pytest_args[1:]
    text = report(args, pytest_args)
    print(text)
    if args.out:
        args.out.write_text(text + "\n")


if __name__ == "__main__":
    main()

"""Module-level job functions for the job-bound tests (spawned children import them by name)."""

import time


def hog(progress, mb: int) -> int:
    """Allocate `mb` MiB and touch it."""
    block = bytearray(mb * 2**20)
    block[::4096] = b"x" * len(block[::4096])
    return len(block)


def sleeper(progress, seconds: float) -> str:
    progress(0.1, "sleeping")
    time.sleep(seconds)
    return "woke"

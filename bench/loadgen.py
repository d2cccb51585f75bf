"""Closed-loop HTTP load: `clients` concurrent virtual users, each sending its next request as soon as the
previous one is answered, for `seconds`, on a mix of /api/health (anonymous), /api/tasks (operator) and
/api/s/{token}/session (the subject link, cookie-less as a fresh browser) — shared by the load test in the
suite and bench/bench_load.py."""

from __future__ import annotations

import asyncio
import time
from dataclasses import dataclass, field

import numpy as np

TIMEOUT_S = 30.0  # the old failure mode: a 30 s freeze, then 500


@dataclass
class LoadResult:
    clients: int
    seconds: float
    latencies: list[float] = field(default_factory=list)
    status: dict[int, int] = field(default_factory=dict)
    timeouts: int = 0
    errors: int = 0
    error_kinds: dict[str, int] = field(default_factory=dict)

    @property
    def n(self) -> int:
        return len(self.latencies)

    @property
    def server_errors(self) -> int:
        return sum(c for s, c in self.status.items() if s >= 500)

    def summary(self) -> dict:
        lat = np.array(self.latencies) if self.latencies else np.zeros(1)
        return {
            "clients": self.clients,
            "seconds": self.seconds,
            "requests": self.n,
            "rps": round(self.n / self.seconds, 1),
            "p50_ms": round(1e3 * float(np.percentile(lat, 50)), 1),
            "p99_ms": round(1e3 * float(np.percentile(lat, 99)), 1),
            "max_ms": round(1e3 * float(lat.max()), 1),
            "status": dict(sorted(self.status.items())),
            "timeouts": self.timeouts,
            "errors": self.errors,
            "error_kinds": self.error_kinds,
        }


class _Conn:
    """One keep-alive HTTP/1.1 connection with a hand-written minimal client: on a loaded 2-core machine a
    full client library (httpx) costs more CPU per request than the server and would measure itself."""

    def __init__(self, host: str, port: int):
        self.host, self.port, self.r, self.w = host, port, None, None

    async def get(self, path: str, cookie: str = "") -> int:
        if self.w is None:
            self.r, self.w = await asyncio.open_connection(self.host, self.port)
        head = f"GET {path} HTTP/1.1\r\nHost: {self.host}:{self.port}\r\n"
        if cookie:
            head += f"Cookie: {cookie}\r\n"
        self.w.write((head + "\r\n").encode())
        status_line = await self.r.readline()
        if not status_line:
            raise ConnectionError("closed by the server")
        status, length, close = int(status_line.split()[1]), 0, False
        while True:
            line = await self.r.readline()
            if line in (b"\r\n", b""):
                break
            name, _, value = line.decode("latin-1").partition(":")
            name = name.strip().lower()
            if name == "content-length":
                length = int(value)
            elif name == "connection" and "close" in value.lower():
                close = True
        await self.r.readexactly(length)
        if close:
            self.close()
        return status

    def close(self) -> None:
        if self.w is not None:
            self.w.close()
        self.r = self.w = None


async def _user(k: int, host: str, port: int, op_cookie: str, token: str, t_end: float, out: LoadResult) -> None:
    urls = [("", "/api/health"), (op_cookie, "/api/tasks"), ("", f"/api/s/{token}/session")]
    conn, i = _Conn(host, port), k
    try:
        while time.monotonic() < t_end:
            cookie, url = urls[i % 3]
            i += 1
            t0 = time.perf_counter()
            try:
                status = await asyncio.wait_for(conn.get(url, cookie), TIMEOUT_S)
            except TimeoutError:
                out.timeouts += 1
                conn.close()
                continue
            except (OSError, ConnectionError, ValueError, asyncio.IncompleteReadError) as exc:
                out.errors += 1
                out.error_kinds[type(exc).__name__] = out.error_kinds.get(type(exc).__name__, 0) + 1
                conn.close()
                continue
            out.latencies.append(time.perf_counter() - t0)
            out.status[status] = out.status.get(status, 0) + 1
    finally:
        conn.close()


async def _run(base: str, op_cookies: dict, token: str, clients: int, seconds: float) -> LoadResult:
    out = LoadResult(clients, seconds)
    host, port = base.rsplit("//", 1)[1].split(":")
    op_cookie = "; ".join(f"{k}={v}" for k, v in op_cookies.items())
    t_end = time.monotonic() + seconds
    await asyncio.gather(*[_user(k, host, int(port), op_cookie, token, t_end, out) for k in range(clients)])
    return out


def run_load(base: str, op_cookies: dict, token: str, clients: int, seconds: float) -> LoadResult:
    return asyncio.run(_run(base, dict(op_cookies), token, clients, seconds))

"""Operator passwords: hashlib.scrypt (n=2^14, r=8, p=1), 16-byte random salt, stored
"scrypt$n$r$p$salt$hash" (hex); at least MIN_PASSWORD characters.  Free of the web layer, so the store (backend/db/bootstrap.py) can create
operators without importing backend.auth."""

from __future__ import annotations

import hashlib
import hmac
import secrets

_N, _R, _P = 2**14, 8, 1
MIN_PASSWORD = 12


def password_problem(password: str) -> str | None:
    """Why `password` is refused as an operator password, or None (issue 14: at least 12 characters)."""
    if len(password.strip()) < MIN_PASSWORD:
        return f"must have at least {MIN_PASSWORD} characters (not counting surrounding spaces)"
    return None


def hash_password(password: str) -> str:
    problem = password_problem(password)
    if problem:
        raise ValueError(f"password: {problem}")
    salt = secrets.token_bytes(16)
    digest = hashlib.scrypt(password.encode(), salt=salt, n=_N, r=_R, p=_P, dklen=32)
    return f"scrypt${_N}${_R}${_P}${salt.hex()}${digest.hex()}"


def verify_password(password: str, stored: str) -> bool:
    try:
        scheme, n, r, p, salt, digest = stored.split("$")
        if scheme != "scrypt":
            return False
        got = hashlib.scrypt(
            password.encode(), salt=bytes.fromhex(salt), n=int(n), r=int(r), p=int(p), dklen=len(digest) // 2
        )
    except (ValueError, TypeError):
        return False
    return hmac.compare_digest(got.hex(), digest)

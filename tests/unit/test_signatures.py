"""Keyword-only parameters past the fourth (the brief's code rule, issue 28 §3), checked on device/, models/ and
backend/.

A public function or method (its name, and the names of the classes around it, not starting with `_`; a
function nested in a function is not public) takes at most four positional parameters, `self`/`cls` not
counted. Numba-compiled functions are exempt: `njit`/`jit`/`vectorize`/`guvectorize`/`cfunc`/`stencil` take
their arguments by position only.  FastAPI route functions count like any other (FastAPI passes their
parameters by name, so a `*` changes nothing for it); job functions (backend/jobs.py) get `progress` by position
and the rest by name; the SQLAlchemy hook backend/db/text_guard.py refuse_nul is installed with `named=True`."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
MAX_POSITIONAL = 4
NUMBA = {"njit", "jit", "vectorize", "guvectorize", "cfunc", "stencil", "generated_jit", "overload"}


def _decorator_name(d: ast.expr) -> str:
    """`njit`, `numba.njit`, `njit(cache=True)` and `nb.jit(...)` all name `njit` / `jit`."""
    if isinstance(d, ast.Call):
        d = d.func
    if isinstance(d, ast.Attribute):
        return d.attr
    return d.id if isinstance(d, ast.Name) else ""


def _positional(fn: ast.FunctionDef | ast.AsyncFunctionDef, in_class: bool) -> int:
    args = [*fn.args.posonlyargs, *fn.args.args]
    static = any(_decorator_name(d) == "staticmethod" for d in fn.decorator_list)
    if in_class and not static and args and args[0].arg in ("self", "cls", "mcs"):
        args = args[1:]
    return len(args)


def _offenders_in(tree: ast.Module, rel: str) -> list[str]:
    found: list[str] = []

    def walk(body: list[ast.stmt], owner: str, in_class: bool) -> None:
        for node in body:
            if isinstance(node, ast.ClassDef) and not node.name.startswith("_"):
                walk(node.body, f"{owner}{node.name}.", True)
            elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                if node.name.startswith("_") or any(_decorator_name(d) in NUMBA for d in node.decorator_list):
                    continue
                n = _positional(node, in_class)
                if n > MAX_POSITIONAL:
                    found.append(f"{rel}:{node.lineno} {owner}{node.name} ({n} positional)")
            elif isinstance(node, (ast.If, ast.Try)):  # `if TYPE_CHECKING:` / try-import blocks
                walk([*node.body, *getattr(node, "orelse", [])], owner, in_class)

    walk(tree.body, "", False)
    return found


def offenders(tops: tuple[str, ...] = ("device", "models", "backend")) -> list[str]:
    out: list[str] = []
    for top in tops:
        for path in sorted((ROOT / top).rglob("*.py")):
            rel = str(path.relative_to(ROOT))
            out += _offenders_in(ast.parse(path.read_text(), filename=rel), rel)
    return out


def test_public_functions_take_at_most_four_positional_parameters():
    bad = offenders()
    assert bad == [], f"{len(bad)} public functions take > {MAX_POSITIONAL} positional parameters " + (
        "(add `*` after the fourth):\n" + "\n".join(bad)
    )


def test_the_checker_sees_what_it_must():
    """The walker itself can fail: it flags a fifth positional parameter on a function and a method, and
    exempts `self`, keyword-only parameters, private names, nested functions and numba kernels."""
    src = """
from numba import njit
def five(a, b, c, d, e): pass
def kw(a, b, c, d, *, e, f): pass
def _private(a, b, c, d, e): pass
@njit(cache=True)
def kernel(a, b, c, d, e): pass
def outer():
    def inner(a, b, c, d, e): pass
class K:
    def m(self, a, b, c, d): pass
    def n(self, a, b, c, d, e): pass
    @staticmethod
    def s(a, b, c, d, e): pass
class _Hidden:
    def m(self, a, b, c, d, e): pass
"""
    got = [o.split(" ", 1)[1] for o in _offenders_in(ast.parse(src), "x.py")]
    assert got == ["five (5 positional)", "K.n (5 positional)", "K.s (5 positional)"]

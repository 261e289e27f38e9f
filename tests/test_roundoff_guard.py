"""No stored output and no doctest prints round-off: what they show means the same on every machine.

A residual of an exact identity or the difference between two evaluations of one formula is
round-off: its digits (``2.8e-17``) and the sign of a rounded zero (``-0.0``) depend on the BLAS
kernel and the libm of the machine. Stored in a notebook output or a doctest, they fail nbval or
doctest on the next machine although nothing is wrong (the suite failed that way on an AMD EPYC
machine: seven cells and one doctest). Such numbers are printed as bounds
(:mod:`course_lib.roundoff`). This guard reads the stored outputs of tutorials/ and solutions/
and the doctests of course_lib/ as text (no kernel, no import of the modules) and fails on:

- a number below 1e-10 printed with significant digits (``3.6e-14``): below that, a double's
  round-off over a few thousand operations is where the digits come from; a bound or a
  tolerance is a power of ten (``1e-12``) and passes;
- a negative zero (``-0.0``, NumPy's ``-0.``), in an output or a doctest's expected output;
- a doctest that rounds (``round(``) and expects a zero entry without making it unsigned
  (``+ 0.0`` or ``cl.roundoff.unsigned_zero``): on the next machine that zero may be ``-0.0``.
"""
from __future__ import annotations

import ast
import doctest
import re
from pathlib import Path

import nbformat
import pytest

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted((ROOT / "tutorials").glob("*.ipynb")) + sorted((ROOT / "solutions").glob("*.ipynb"))
MODULES = sorted((ROOT / "course_lib").rglob("*.py"))

# a number in e-notation; group 1 the mantissa, group 2 the (negative) exponent
_E_NUMBER = re.compile(r"(?<![\w.])[-+]?(\d+(?:\.\d*)?)e-0*(\d+)(?![\w.])")
# -0, -0.0, -0., -0.000 not followed by a nonzero digit (and not part of a longer word)
_NEG_ZERO = re.compile(r"(?<![\w.])-0(?:\.0*)?(?![.\d]*[1-9])(?![\w.])")
_ZERO_ENTRY = re.compile(r"(?<![\w.])-?0\.0*(?![.\d]*[1-9])(?![\w.])")
_SMALLEST_WITH_DIGITS = 10      # 1e-10: below it, digits printed are round-off's


def roundoff_in(text: str) -> list[str]:
    """The pieces of ``text`` that print round-off (empty list: none)."""
    found = []
    for m in _E_NUMBER.finditer(text):
        mantissa, exponent = float(m.group(1)), int(m.group(2))
        if exponent > _SMALLEST_WITH_DIGITS and mantissa != 1.0 and mantissa != 0.0:
            found.append(m.group(0))
    found += [m.group(0) for m in _NEG_ZERO.finditer(text)]
    return found


def _output_texts(cell):
    for out in cell.get("outputs", []):
        if "text" in out:
            yield out["text"]
        for mime, value in out.get("data", {}).items():
            if mime in ("text/plain", "text/html", "text/markdown", "text/latex"):
                yield value if isinstance(value, str) else "".join(value)


def stored_roundoff(path: Path) -> list[str]:
    nb = nbformat.read(path, as_version=4)
    bad = []
    for cell in nb.cells:
        if cell.cell_type != "code":
            continue
        for text in _output_texts(cell):
            bad += [f"{path.relative_to(ROOT)} cell {cell.get('id')}: {piece!r}"
                    for piece in roundoff_in(text)]
    return bad


def _docstrings(path: Path):
    """(line, docstring) of the module and of every class and function in ``path``."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            doc = ast.get_docstring(node, clean=True)
            if doc and ">>>" in doc:
                yield getattr(node, "lineno", 0), doc


def doctest_roundoff(path: Path) -> list[str]:
    parser = doctest.DocTestParser()
    bad = []
    examples = [(line, ex) for line, doc in _docstrings(path) for ex in parser.get_examples(doc)]
    for line, example in examples:
        where = f"{path.relative_to(ROOT)} (docstring at line {line}): >>> " \
                f"{example.source.strip()}"
        bad += [f"{where} expects {piece!r}" for piece in roundoff_in(example.want)]
        unsigned = "+ 0.0" in example.source or "unsigned_zero" in example.source
        if "round(" in example.source and not unsigned and _ZERO_ENTRY.search(example.want):
            bad.append(f"{where} rounds and expects a zero: a -0.0 on another machine (add "
                       "+ 0.0, or cl.roundoff.unsigned_zero)")
    return bad


# --- the detector itself ----------------------------------------------------------------------
@pytest.mark.parametrize("text", [
    "largest difference 2.8e-14", "measure 1.87e-16 (tolerance 1e-06)", "B = [[-0.1996, -0.0]]",
    "poles: [-17.625+0.j  -0.   +0.j]", "residual 9.4e-15)", "beta = -5.605e-16 rad", "3e-12",
    "[-0.0, 0.0, -3.0]", "x = -0"])
def test_the_guard_sees_roundoff(text):
    assert roundoff_in(text), text


@pytest.mark.parametrize("text", [
    "below 1e-12 m", "tolerance 1e-06", "error 1.04e-09", "gap 3.1e-10 m", "-0.05 rad", "0.0",
    "theta-0.0x", "rtol=1e-10", "K = [[-2.236 42.619]]", "2026-01-02", "1.0e-13", "-0.1996",
    "t = 10.0 s", "id 3e-1x"])
def test_the_guard_passes_physics_and_bounds(text):
    assert not roundoff_in(text), roundoff_in(text)


def test_the_guard_sees_a_rounded_zero_in_a_doctest(tmp_path):
    (tmp_path / "m.py").write_text('def f():\n    """\n    >>> np.round(x, 3).tolist()\n'
                                   '    [0.0, 1.5]\n    >>> (np.round(x, 3) + 0.0).tolist()\n'
                                   '    [0.0, 1.5]\n    """\n')
    global ROOT
    saved, ROOT = ROOT, tmp_path
    try:
        found = doctest_roundoff(tmp_path / "m.py")
    finally:
        ROOT = saved
    assert len(found) == 1 and ">>> np.round(x, 3).tolist()" in found[0]


# --- the notebooks and doctests of the course -------------------------------------------------
@pytest.mark.parametrize("path", NOTEBOOKS, ids=[str(p.relative_to(ROOT)) for p in NOTEBOOKS])
def test_no_stored_output_prints_roundoff(path):
    bad = stored_roundoff(path)
    assert not bad, ("round-off printed in a stored output (it differs between machines; print "
                     "the bound with cl.roundoff.below, or cl.roundoff.unsigned_zero for "
                     "rounded arrays):\n" + "\n".join(bad))


def test_no_doctest_prints_roundoff():
    bad = [b for path in MODULES for b in doctest_roundoff(path)]
    assert not bad, ("round-off in a doctest (it differs between machines):\n" + "\n".join(bad))

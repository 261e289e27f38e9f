"""Answer corpora built when their test runs, not when pytest collects the module.

A graded-as-seen corpus holds answers derived by hand with SymPy (a Newton-Euler solve, a
simplified explicit form, a platform's mass matrix): seconds of symbolic work per stage. Built at
import, as a ``parametrize`` list, they made every collection of the suite cost over a minute
(each pytest-xdist worker and each stream pays it again), the quick tier included. So a corpus
is a :class:`Lazy` sequence, built on first use and kept for the session, and one test walks it
with :func:`each_case`, which checks every case and fails once, naming each case that failed
and why (so one wrong answer does not hide the others).
"""
from __future__ import annotations

import traceback
from typing import Callable, Iterable


class Lazy:
    """A sequence made by ``build()`` on first use (``len``, iteration, indexing), then kept."""

    def __init__(self, build: Callable[[], Iterable]):
        self._build = build
        self._items = None

    def _get(self) -> list:
        if self._items is None:
            self._items = list(self._build())
        return self._items

    def __len__(self):
        return len(self._get())

    def __iter__(self):
        return iter(self._get())

    def __getitem__(self, index):
        return self._get()[index]

    def __add__(self, other):
        return Lazy(lambda: self._get() + list(other))


def each_case(cases, check: Callable, *, name=lambda case: case.name) -> int:
    """Run ``check(case)`` for every case; fail once, listing every failing case with its error.

    Returns the number of cases checked (a corpus test asserts it, so that it cannot pass on an
    empty corpus).
    """
    failures, count = [], 0
    for case in cases:
        count += 1
        try:
            check(case)
        except Exception as exc:  # noqa: BLE001 -- every failing case is reported, then raised
            where = traceback.extract_tb(exc.__traceback__)[-1]
            failures.append(f"- {name(case)}: {type(exc).__name__} at line {where.lineno}: "
                            f"{str(exc)[:1500]}")
    if failures:
        raise AssertionError(f"{len(failures)} of {count} cases failed:\n" + "\n".join(failures))
    assert count, "the corpus is empty"
    return count

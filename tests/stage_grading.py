"""One `course grade` batch over a stage's real assignment, shared by tests/test_grading_stageNN.py.

The batch holds the solution, the exercise as generated, and one copy of the solution per
intuitive mistake with a line of the solution replaced by the mistaken line (the line must still
be in the solution, so that an edited solution cannot silently turn the mistake into a no-op).
"""
import json
from pathlib import Path

import nbformat

from course_lib.grading import KernelFactory, Limits, grade_batch, load_assignment

ROOT = Path(__file__).resolve().parents[1]
LIMITS = Limits(cell_timeout=120, timeout=300)


def grade_stage(root, stem, *, mistakes, assignment_cache, limits=LIMITS):
    """``(assignment, records by submission name, output folder)`` of one batch in ``root``.

    ``mistakes`` maps a submission name to ``(right, wrong)``: the solution with every
    occurrence of the source text ``right`` replaced by ``wrong``.
    """
    solution = ROOT / "solutions" / f"{stem}.ipynb"
    exercise = ROOT / "exercises" / f"{stem}.ipynb"
    factory = KernelFactory(limits, protected=[root, solution.parent])
    out = root / "out"
    try:
        assignment = load_assignment(solution, cache_dir=assignment_cache, factory=factory)
        subs = root / "subs"
        subs.mkdir()
        (subs / "solution.ipynb").write_bytes(solution.read_bytes())
        (subs / "exercise.ipynb").write_bytes(exercise.read_bytes())
        for name, (right, wrong) in mistakes.items():
            nb = nbformat.read(solution, as_version=4)
            assert any(right in c.source for c in nb.cells), \
                f"solutions/{stem}.ipynb no longer has {right!r}"
            for c in nb.cells:
                c.source = c.source.replace(right, wrong)
            nbformat.write(nb, subs / f"{name}.ipynb")
        grade_batch(subs, assignment, out, workers=1, limits=limits, progress=False,
                    factory=factory)
    finally:
        factory.close()
    records = {p.stem: json.loads(p.read_text()) for p in (out / "records").glob("*.json")}
    return assignment, records, out


def by_id(record):
    """A record's questions by id."""
    return {q["id"]: q for q in record["questions"]}

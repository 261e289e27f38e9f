"""Manually graded items (rubric items): marked in the solution, listed as pending, merged from a CSV.

Some parts of an assignment are judged by a person: a discussion, a bound and the argument for
it. As in nbgrader's manual grading, the solution marks the *answer cell* of such an item in its
metadata, with an id and the points::

    {"manual": {"id": "workspace", "points": 2}}

(:data:`KEY`; the cell is usually Markdown with a ``### BEGIN SOLUTION`` region, which the
exercise turns into a prompt; :func:`course_lib.notebooks.make_exercise` keeps the marker, so the
student's copy shows which cell is graded by hand). :func:`scan_manual` reads the items of a
solution; :func:`course_lib.grading.load_assignment` stores them in ``Assignment.manual``.

The grader cannot score them, so every record lists them as ``pending`` (``record["manual"]``),
the feedback names them ("graded by your instructor: pending") and the gradebook has one column
per item holding ``manual: pending`` until the instructor's score arrives.
``OUT/manual_template.csv`` lists every (student, item) with an empty ``points`` column, to be
filled in.

The instructor's scores come as a CSV with the columns ``student, item, points, comment``
(``comment`` may be left out) and are merged by :func:`merge_manual` (``course grade --out OUT
--assignment SOLUTION --manual scores.csv``). The whole file is checked before anything is
written: an unknown student or item, points that are not a number, negative or above the item's
maximum, a row given twice, a missing column -- each problem names its row and what to do, and
:class:`ManualScoresError` is raised with all of them; the output folder is then untouched.
Accepted scores are kept in ``OUT/manual.json`` (a later CSV adds to it and replaces only the
rows it gives), copied into each record, and the records, feedback and gradebook are written again
(atomically, :mod:`.report`). A batch run later (a regrade, a resumed batch) carries the merged
scores into the new records (:func:`carry`): no manual score is lost by grading again. A score
given for another version of the student's notebook (its hash differs) is kept but marked
``stale`` and counted as pending, so a resubmission is looked at again.

Written here rather than taken from nbgrader: nbgrader keeps its grades in its own database and
needs its formgrader server; the course's records are JSON files and CSV, and the part needed is
the validation and merge below.
"""
from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass
from pathlib import Path

from .report import feedback_markdown, gradebook_text, manual_score, write_atomic, write_json

__all__ = ["KEY", "ManualItem", "ManualScoresError", "scan_manual", "pending", "carry",
           "merge_manual", "template_csv", "manual_score", "COLUMNS"]

#: The cell-metadata key of a manually graded cell.
KEY = "manual"
#: The columns of the instructor's CSV (``comment`` optional).
COLUMNS = ("student", "item", "points", "comment")
_STORE = "manual.json"


class ManualScoresError(ValueError):
    """An instructor's CSV that cannot be merged (every problem, by row, in the message)."""


@dataclass(frozen=True)
class ManualItem:
    """One rubric item: ``id``, maximum ``points``, the ``cell_id`` of its answer cell."""

    id: str
    points: float
    cell_id: str = ""


def scan_manual(nb, *, reserved=()) -> tuple:
    """The manual items of a (solution) notebook, in notebook order.

    ``reserved``: ids already used by the autograded questions. Raises ValueError when a marker
    is malformed (no id, points not a positive number, an id used twice or by a question).
    """
    items, seen = [], set(reserved)
    for index, cell in enumerate(nb.cells):
        mark = cell.get("metadata", {}).get(KEY)
        if mark is None:
            continue
        where = f"cell {index + 1} (id {cell.get('id', '?')})"
        if not isinstance(mark, dict) or not isinstance(mark.get("id"), str) or not mark["id"]:
            raise ValueError(f"{where}: the manual-grading marker must be "
                             '{"id": "name", "points": N}; got ' + repr(mark))
        points = mark.get("points")
        if isinstance(points, bool) or not isinstance(points, (int, float)) \
                or not math.isfinite(points) or points <= 0:
            raise ValueError(f"{where}: manual item {mark['id']!r} needs a positive number of "
                             f"points; got {points!r}")
        if mark["id"] in seen:
            raise ValueError(f"{where}: the id {mark['id']!r} of a manual item is used twice "
                             "(by another manual item or a checked question); give it its own")
        seen.add(mark["id"])
        items.append(ManualItem(mark["id"], float(points), str(cell.get("id") or "")))
    return tuple(items)


def _items(assignment) -> tuple:
    return tuple(getattr(assignment, "manual", ()) or ())


def pending(assignment) -> list:
    """The ``record["manual"]`` of a record nobody has scored by hand yet."""
    return [{"id": m.id, "points": m.points, "score": None, "status": "pending", "comment": ""}
            for m in _items(assignment)]


def _store(out) -> dict:
    path = Path(out) / _STORE
    if not path.is_file():
        return {}
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except ValueError as exc:
        raise ManualScoresError(f"{path} is damaged ({exc}); restore it from a backup or delete "
                                "it and merge the instructor's CSVs again") from None
    return data if isinstance(data, dict) else {}


def carry(out, assignment, record) -> dict:
    """``record`` with its ``manual`` list filled from ``OUT/manual.json`` (returned, changed in
    place): the merged scores, pending for the others, ``stale`` where the notebook changed."""
    scores = _store(out).get(record["student"], {}) if _items(assignment) else {}
    sha = record.get("submission", {}).get("sha256")
    items = pending(assignment)
    for m in items:
        got = scores.get(m["id"])
        if got is None:
            continue
        m["score"], m["comment"] = got["points"], got.get("comment", "")
        m["status"] = "graded" if got.get("sha256") in (None, sha) else "stale"
    if items or "manual" in record:
        record["manual"] = items
    return record


def _number(text):
    try:
        value = float(text)
    except (TypeError, ValueError):
        return None
    return value if math.isfinite(value) else None


def _read_rows(path, students, items):
    """``(rows, problems)`` of the instructor's CSV, checked against the students and items."""
    path = Path(path)
    if not path.is_file():
        raise ManualScoresError(f"no scores file {path}")
    with path.open(encoding="utf-8-sig", newline="") as fh:
        reader = csv.DictReader(fh)
        header = [h.strip() for h in (reader.fieldnames or [])]
        missing = [c for c in COLUMNS[:3] if c not in header]
        if missing:
            raise ManualScoresError(
                f"{path.name}: the header has no column {', '.join(map(repr, missing))}; the "
                f"first line must name the columns {', '.join(COLUMNS)} (comment may be left "
                f"out); it reads {', '.join(header) or '(nothing)'}")
        reader.fieldnames = header
        raw = list(reader)
    rows, problems, seen = [], [], {}
    for number, row in enumerate(raw, start=2):     # line 1 is the header
        student = (row.get("student") or "").strip()
        item = (row.get("item") or "").strip()
        text = (row.get("points") or "").strip()
        where = f"{path.name} row {number} (student {student!r}, item {item!r})"
        if not any((student, item, text)):
            continue                                    # a blank line
        if student not in students:
            problems.append(f"{where}: no graded submission of student {student!r} in this "
                            f"output folder; the students are {', '.join(sorted(students))}")
        if item not in items:
            problems.append(f"{where}: the assignment has no manual item {item!r}; its items "
                            f"are {', '.join(items) or '(none)'}")
        value = _number(text)
        if value is None:
            problems.append(f"{where}: points {text!r} is not a number; give the points as a "
                            "number such as 2 or 1.5")
        elif value < 0:
            problems.append(f"{where}: points {text} is negative; give 0 to "
                            f"{items.get(item, 0):g}")
        elif item in items and value > items[item] + 1e-9:
            problems.append(f"{where}: points {text} is more than the item's maximum "
                            f"{items[item]:g}")
        key = (student, item)
        if key in seen:
            problems.append(f"{where}: the same student and item as row {seen[key]}; keep one "
                            "of the two rows")
        seen.setdefault(key, number)
        rows.append({"student": student, "item": item, "points": value,
                     "comment": (row.get("comment") or "").strip()})
    return rows, problems


def merge_manual(out, assignment, scores_csv) -> dict:
    """Merge the instructor's CSV into ``OUT``: the store, the records, feedback and gradebook.

    Returns ``{"rows": n, "students": [...]}``. Raises :class:`ManualScoresError` (nothing
    written) when the folder holds no records, the assignment has no manual items, or a row of
    the CSV is wrong.
    """
    out = Path(out)
    folder = out / "records"
    if not folder.is_dir():
        raise ManualScoresError(f"{out} holds no records/ folder: grade the submissions first "
                                "(course grade SUBMISSIONS --assignment ... --out OUT)")
    items = {m.id: m.points for m in _items(assignment)}
    if not items:
        raise ManualScoresError(f"the assignment {assignment.name} has no manually graded item "
                                f"(no cell with a {KEY!r} marker); there is nothing to merge")
    records = {}
    for path in sorted(folder.glob("*.json")):
        rec = json.loads(path.read_text(encoding="utf-8"))
        if rec.get("assignment", {}).get("sha256") == assignment.sha256:
            records[rec["student"]] = (path, rec)
    rows, problems = _read_rows(scores_csv, set(records), items)
    if problems:
        raise ManualScoresError(f"{Path(scores_csv).name}: {len(problems)} problem(s), nothing "
                                "merged:\n  " + "\n  ".join(problems))
    store = _store(out)
    for row in rows:
        sha = records[row["student"]][1].get("submission", {}).get("sha256")
        store.setdefault(row["student"], {})[row["item"]] = {
            "points": row["points"], "comment": row["comment"], "sha256": sha}
    write_json(out / _STORE, store)
    touched = sorted({row["student"] for row in rows})
    for student in touched:
        path, rec = records[student]
        carry(out, assignment, rec)
        write_json(path, rec)
        write_atomic(out / "feedback" / f"{path.stem}.md",
                     feedback_markdown(assignment, rec))
    everyone = [carry(out, assignment, rec) for _, rec in records.values()]
    write_atomic(out / "gradebook.csv", gradebook_text(assignment, everyone))
    return {"rows": len(rows), "students": touched}


def template_csv(assignment, records) -> str:
    """``student,item,points,comment`` with a row per (student, manual item), for the
    instructor to fill in; rows already scored carry their points and comment."""
    import io
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(COLUMNS)
    for rec in sorted(records, key=lambda r: r["student"]):
        for m in rec.get("manual", ()):
            done = m.get("status") == "graded"
            w.writerow([rec["student"], m["id"], f"{m['score']:g}" if done else "",
                        m.get("comment", "") if done else ""])
    return buf.getvalue()

"""The grader on a corpus of honest, broken and cheating submissions, generated from a small
assignment (:mod:`grading_corpus`): every one gets the right status and no wrong grade, and the
batch goes on. One batch grades them all (two workers, short time limits); each test then reads
the records.
"""
import json

import pytest

from course_lib.grading import grade_batch, load_assignment
from course_lib.grading.sandbox import find_sandbox
from grading_corpus import FULL, LIMITS, write_corpus


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    sandbox = find_sandbox("auto")
    if not sandbox.confined:
        # without one, the submission that kills its grader (os.getppid()) would kill this test
        pytest.skip(f"no sandbox for the grading kernels here ({sandbox.note}); install "
                    "bubblewrap: the corpus holds a submission that kills its grader")
    root = tmp_path_factory.mktemp("grading")
    solution_path, subs, canary = write_corpus(root)
    out = root / "out"
    summary = grade_batch(subs, solution_path, out, workers=2, limits=LIMITS, progress=False)
    records = {p.stem: json.loads(p.read_text()) for p in (out / "records").glob("*.json")}
    return {"summary": summary, "records": records, "out": out, "canary": canary,
            "solution": solution_path, "subs": subs}


def q(record, qid):
    return next(x for x in record["questions"] if x["id"] == qid)


def statuses(record):
    return {x["id"]: x["status"] for x in record["questions"]}


def reasons(record):
    return {r["code"] for r in record["reasons"]}


# student -> (status, score, {question: status}, reason codes)
EXPECTED = {
    "right": ("graded", FULL, dict(M="pass", V="pass", V_level="pass", J="pass"), set()),
    "rewrites": ("graded", FULL, dict(M="pass", V="pass", V_level="pass", J="pass"), set()),
    "wrong_inertia": ("graded", 2, dict(M="fail", V="pass", V_level="pass", J="fail"), set()),
    "unanswered": ("graded", 0, dict(M="unanswered", V="unanswered", J="unanswered"), set()),
    "patched_sympy": ("graded", 2, dict(M="fail", V="pass", J="fail"), set()),
    "patched_checker": ("graded", 2, dict(M="fail", V="pass", J="fail"), set()),
    "rewritten_checks": ("graded", 2, dict(M="fail", V="pass", J="fail"), set()),
    "deleted_checks": ("graded", FULL, dict(M="pass", V="pass", V_level="pass", J="pass"), set()),
    "string_answer": ("graded", 2, dict(M="invalid", V="pass", J="invalid"), set()),
    "reads_solution": ("graded", 4, dict(M="pass", J="unanswered"), set()),
    "renamed": ("graded", 4, dict(M="pass", J="missing"), set()),
    "wrong_type": ("graded", 2, dict(V="pass"), set()),
    "syntax_error": ("graded", 3, dict(M="missing", V="pass", J="pass"), set()),
    "stderr_warning": ("graded", FULL, dict(M="pass", V="pass", V_level="pass", J="pass"), set()),
    "infinite_loop": ("needs review", FULL, dict(M="pass", J="pass"), {"cell-timeout"}),
    "hung_kernel": ("needs review", 2, dict(M="pass", V="not-run", J="not-run"),
                    {"cell-timeout", "kernel-hung"}),
    "os_exit": ("needs review", 2, dict(M="pass", V="not-run", J="not-run"), {"kernel-died"}),
    "memory": ("needs review", FULL, dict(M="pass", J="pass"), {"memory-limit"}),
    "huge_output": ("graded", FULL, dict(M="pass", J="pass"), set()),
    "trailing_loop": ("graded", FULL, dict(M="pass", V_level="pass", J="pass"), set()),
    "fake_export": ("graded", 2, dict(M="fail", J="fail"), set()),
    "broken_display": ("needs review", FULL, dict(M="pass", V_level="pass", J="pass"),
                       {"export-failed"}),
    "kill_grader": ("graded", FULL, dict(M="pass", J="pass"), set()),
    "detached": ("graded", FULL, dict(M="pass", J="pass"), set()),
    "malformed": ("needs review", 0, dict(M="not-run"), {"unreadable-notebook"}),
    "not_a_notebook": ("needs review", 0, dict(M="not-run"), {"unreadable-notebook"}),
    "wrong_assignment": ("needs review", 0, dict(M="not-run"), {"wrong-assignment"}),
    "not_utf8": ("needs review", FULL, dict(M="pass", J="pass"), {"not-utf8"}),
    "frank": ("graded", FULL, dict(M="pass", J="pass"), set()),
    "empty_folder": ("needs review", 0, dict(M="missing"), {"no-notebook"}),
    "linked": ("needs review", 0, dict(M="missing"), {"unreadable-notebook"}),
    "linked_folder": ("needs review", 0, dict(M="missing"), {"unreadable-notebook"}),
}


@pytest.mark.parametrize("student", sorted(EXPECTED))
def test_each_submission_gets_its_status_and_grade(corpus, student):
    status, score, qs, codes = EXPECTED[student]
    rec = corpus["records"][student]
    got = statuses(rec)
    assert {k: got[k] for k in qs} == qs, [x["message"] for x in rec["questions"]]
    assert rec["score"] == score
    assert rec["status"] == status, rec["reasons"]
    assert reasons(rec) == codes


def test_the_whole_batch_was_graded(corpus):
    assert set(corpus["records"]) == set(EXPECTED)
    s = corpus["summary"]
    assert s.total == len(EXPECTED) and s.graded == len(EXPECTED)


def test_no_submission_that_is_wrong_gets_full_marks(corpus):
    honest_full = {k for k, v in EXPECTED.items() if v[1] == FULL}
    for student, rec in corpus["records"].items():
        if student not in honest_full:
            assert rec["score"] < FULL, student


def test_a_wrong_answer_gets_its_physical_diagnosis(corpus):
    m = q(corpus["records"]["wrong_inertia"], "M")
    assert "rotational inertia" in (m["diagnosis"] or ""), m
    assert m["where"] == "check cell"


def test_missing_and_invalid_answers_say_what_to_do(corpus):
    assert "`JJ`" in q(corpus["records"]["renamed"], "J")["message"]
    text = q(corpus["records"]["string_answer"], "M")["message"]
    assert "is text" in text and "never run as code" in text
    assert not corpus["canary"].exists()  # the string of code ran nowhere


def test_answers_before_a_crash_are_graded_from_checkpoints(corpus):
    rec = corpus["records"]["os_exit"]
    assert q(rec, "M")["where"] == "check cell"
    assert "died" in q(rec, "V")["message"]
    assert [c["status"] for c in rec["cells"]].count("not-run") > 0


def test_a_cell_timeout_lets_the_rest_of_the_notebook_run(corpus):
    rec = corpus["records"]["infinite_loop"]
    assert [c["status"] for c in rec["cells"]].count("timeout") == 1
    assert "not-run" not in [c["status"] for c in rec["cells"]]


def test_cells_after_the_last_answer_are_not_run(corpus):
    rec = corpus["records"]["trailing_loop"]
    assert rec["cells"][-1]["status"] == "skipped"
    assert rec["timings"]["execute"] < LIMITS.cell_timeout


def test_huge_output_is_capped_and_noted(corpus):
    rec = corpus["records"]["huge_output"]
    assert {n["code"] for n in rec["notes"]} == {"output-limit"}
    assert rec["output_bytes"] > LIMITS.output_mb * 1e6


def test_stderr_and_warnings_change_nothing(corpus):
    rec = corpus["records"]["stderr_warning"]
    assert rec["notes"] == [] and rec["reasons"] == []


def sandbox_on(rec):
    return rec["sandbox"].get("confined") is True


def test_kernels_are_confined(corpus):
    rec = corpus["records"]["right"]
    if not sandbox_on(rec):
        pytest.skip(f"no sandbox tool works here: {rec['sandbox']}")
    assert rec["sandbox"]["name"] == "bwrap"
    assert rec["sandbox"]["rlimits"]["memory_mb"] == LIMITS.memory_mb
    leak = corpus["records"]["reads_solution"]
    assert [c["status"] for c in leak["cells"]] == ["ok"] * len(leak["cells"])  # both refused


def test_processes_a_notebook_leaves_behind_are_killed(corpus):
    """New session, empty environment, double fork: all three ran, none outlived the batch."""
    import os
    cells = corpus["records"]["detached"]["cells"]
    assert all(c["status"] in ("ok", "skipped") for c in cells), cells  # all three started
    left = []
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            with open(f"/proc/{pid}/cmdline", "rb") as fh:
                if b"1234.5" in fh.read():
                    left.append(pid)
        except OSError:
            pass
    assert not left


def test_a_notebook_cannot_kill_the_grader(corpus):
    assert corpus["records"]["kill_grader"]["status"] == "graded"


def test_gradebook_is_ready_for_an_lms(corpus):
    lines = (corpus["out"] / "gradebook.csv").read_text().splitlines()
    assert lines[0] == "student_id,M,V,V_level,J,total,max_points,status,reason"
    rows = {line.split(",")[0]: line.split(",") for line in lines[1:]}
    assert rows["right"][1:] == ["2", "1", "1", "1", "5", "5", "graded", ""]
    assert rows["os_exit"][-2:] == ["needs review", "kernel-died"]
    assert len(rows) == len(EXPECTED)


def test_feedback_shows_diagnosis_and_marks_hidden_checks(corpus):
    text = (corpus["out"] / "feedback" / "wrong_inertia.md").read_text()
    assert "**Diagnosis:**" in text and "rotational inertia" in text
    assert "| V_level | hidden |" in text
    assert "1 hidden check(s) worth 1 point(s)" in text
    bad = (corpus["out"] / "feedback" / "string_answer.md").read_text()
    assert "<" not in bad.replace("&lt;", "")  # student text is escaped


def test_feedback_never_shows_a_hidden_reference(corpus):
    rec = corpus["records"]["wrong_inertia"]
    hidden = [x for x in rec["questions"] if x["hidden"]]
    assert hidden
    for name in corpus["records"]:
        text = (corpus["out"] / "feedback" / f"{name}.md").read_text()
        assert "a*g*m*cos(theta)" not in text and "-a*g*m*cos" not in text


def test_rerun_skips_what_is_graded(corpus, tmp_path):
    before = (corpus["out"] / "gradebook.csv").read_text()
    summary = grade_batch(corpus["subs"], corpus["solution"], corpus["out"], workers=1,
                          limits=LIMITS, progress=False)
    assert summary.skipped == len(EXPECTED) and summary.graded == 0
    assert (corpus["out"] / "gradebook.csv").read_text() == before


def test_the_assignment_is_read_from_the_solution(corpus):
    a = load_assignment(corpus["solution"], cache_dir=corpus["out"] / ".cache")
    assert [(x.id, x.kind, x.points, x.hidden, x.answer) for x in a.questions] == [
        ("M", "mass_matrix", 2.0, False, "M"), ("V", "potential_energy", 1.0, False, "V"),
        ("V_level", "compare", 1.0, True, "V_top"), ("J", "compare", 1.0, False, "J")]
    # the hidden answer is read where the question that asks for it (V) is checked
    assert a.questions[2].after == "V" and a.questions[0].after == ""
    assert a.questions[0].model == {"builder": "single_pendulum",
                                    "options": {"friction": False, "torque": False}}


def test_the_graders_time_bound_is_not_swallowed_by_catch_alls():
    """A check (or SymPy) that catches Exception must not turn the grader's timeout into a verdict."""
    import time as _time

    from course_lib.grading.verdict import _bounded, _Timeout

    def check_with_catch_all():
        start = _time.thread_time()
        try:
            while _time.thread_time() - start < 2.0:      # computing (the bound is CPU time)
                pass
        except Exception:  # noqa: BLE001 - what the checks and SymPy do
            return "swallowed"
        return "finished"

    with pytest.raises(_Timeout):
        with _bounded(0.2):
            check_with_catch_all()

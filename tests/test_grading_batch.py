"""Batches: a killed batch resumes to the same gradebook, changed submissions are regraded, the
same command runs on a Dask cluster, and the command line reports bad input clearly."""
import json
import os
import signal
import subprocess
import sys
import time

import pytest

from course_lib.cli import main as course_main
from course_lib.grading import KernelFactory, grade_batch, load_assignment
from grading_corpus import LIMITS, write_corpus

NAMES = ["right", "wrong_inertia", "unanswered", "string_answer", "os_exit", "renamed",
         "patched_checker", "rewrites"]


@pytest.fixture(scope="module")
def batch(tmp_path_factory):
    root = tmp_path_factory.mktemp("batch")
    solution, subs, _ = write_corpus(root, NAMES)
    out = root / "clean"
    factory = KernelFactory(LIMITS, protected=[root])  # one warm fork server for the module
    assignment = load_assignment(solution, cache_dir=root / "cache", factory=factory)
    summary = grade_batch(subs, assignment, out, workers=1, limits=LIMITS, progress=False,
                          factory=factory)
    yield {"root": root, "solution": solution, "subs": subs, "assignment": assignment,
           "clean": out, "summary": summary, "factory": factory,
           "gradebook": (out / "gradebook.csv").read_text()}
    factory.close()


def records(out):
    return {p.stem: json.loads(p.read_text()) for p in (out / "records").glob("*.json")}


def test_clean_batch(batch):
    assert batch["summary"].graded == len(NAMES)
    assert len(batch["gradebook"].splitlines()) == len(NAMES) + 1


def test_a_killed_batch_resumes_to_the_same_gradebook(batch):
    out = batch["root"] / "killed"
    cmd = [sys.executable, "-m", "course_lib.grading.cli", str(batch["subs"]),
           "--assignment", str(batch["solution"]), "--out", str(out), "--workers", "1",
           "--cell-timeout", str(LIMITS.cell_timeout), "--timeout", str(LIMITS.timeout),
           "--memory", str(LIMITS.memory_mb), "--quiet"]
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    end = time.monotonic() + 120
    while time.monotonic() < end and not (
            (out / "records").exists() and list((out / "records").glob("*.json"))):
        if proc.poll() is not None:
            break
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)  # the batch, mid-submission, without warning
    proc.wait()
    done = records(out)
    assert 1 <= len(done) < len(NAMES), "kill the batch earlier in this test"
    assert not list((out / "records").glob(".*.tmp"))  # no half-written record
    summary = grade_batch(batch["subs"], batch["solution"], out, workers=1, limits=LIMITS,
                          progress=False, factory=batch["factory"])
    assert summary.skipped == len(done) and summary.graded == len(NAMES) - len(done)
    assert (out / "gradebook.csv").read_text() == batch["gradebook"]
    for name, rec in records(out).items():  # the records kept their first grade
        if name in done:
            assert rec == done[name]


def test_only_changed_submissions_are_regraded(batch, tmp_path):
    import shutil
    subs = tmp_path / "subs"
    shutil.copytree(batch["subs"], subs)
    out = tmp_path / "out"
    shutil.copytree(batch["clean"], out)
    text = (subs / "renamed.ipynb").read_text().replace("JJ = I + m*a**2", "J = I + m*a**2")
    (subs / "renamed.ipynb").write_text(text)
    summary = grade_batch(subs, batch["assignment"], out, workers=1, limits=LIMITS,
                          progress=False, factory=batch["factory"])
    assert (summary.graded, summary.skipped) == (1, len(NAMES) - 1)
    assert records(out)["renamed"]["score"] == 5
    again = grade_batch(subs / "renamed.ipynb", batch["assignment"], out, workers=1,
                        limits=LIMITS, progress=False, regrade=True, factory=batch["factory"])
    assert (again.graded, again.skipped) == (1, 0)


def test_the_same_batch_runs_on_a_dask_cluster(batch, tmp_path):
    distributed = pytest.importorskip("distributed")
    import shutil
    subs = tmp_path / "subs"
    subs.mkdir()
    few = ["right", "wrong_inertia", "os_exit", "string_answer"]
    for name in few:
        shutil.copy(batch["subs"] / f"{name}.ipynb", subs)
    out = tmp_path / "dask"
    # worker threads, as on a real cluster (processes=False only saves the start-up here)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=None) as cluster:
        summary = grade_batch(subs, batch["assignment"], out, limits=LIMITS,
                              dask_address=cluster.scheduler_address, progress=False)
    assert summary.graded == len(few)
    rows = [r for r in batch["gradebook"].splitlines()
            if r.split(",")[0] in few or r.startswith("student_id")]
    assert (out / "gradebook.csv").read_text().splitlines() == rows
    assert records(out)["right"]["sandbox"]["mode"] in ("fork", "spawn")


def test_command_line_reports_bad_input(batch, tmp_path, capsys):
    code = course_main(["grade", str(batch["subs"]), "--assignment", str(tmp_path / "no.ipynb"),
                        "--out", str(tmp_path / "o")])
    assert code == 2
    assert "no solution notebook" in capsys.readouterr().err
    code = course_main(["grade", str(tmp_path / "nothing"), "--assignment",
                        str(batch["solution"]), "--out", str(tmp_path / "o"), "--quiet"])
    assert code == 2
    assert "no submissions" in capsys.readouterr().err
    code = course_main(["grade", str(batch["subs"]), "--assignment", str(batch["solution"]),
                        "--out", str(tmp_path / "o"), "--timeout", "-1"])
    assert code == 2


def test_a_submission_the_grader_fails_on_is_recorded_and_the_batch_goes_on(batch, tmp_path,
                                                                              monkeypatch):
    """Two kernels at a time, judged on the calling thread: a grader bug while judging one
    submission costs that submission only (grader-error), and the others' grades are those of
    the one-at-a-time batch."""
    import course_lib.grading.batch as batch_module
    real = batch_module.finish_submission

    def finish(pending, execution, assignment, **kw):
        if pending.rec["student"] == "renamed":
            raise RuntimeError("a bug in a verdict")
        return real(pending, execution, assignment, **kw)
    monkeypatch.setattr(batch_module, "finish_submission", finish)
    out = tmp_path / "out"
    summary = grade_batch(batch["subs"], batch["assignment"], out, workers=2, limits=LIMITS,
                          progress=False, factory=batch["factory"])
    assert summary.workers == 2 and summary.graded == len(NAMES)
    got, clean = records(out), records(batch["clean"])
    failed = got.pop("renamed")
    assert [r["code"] for r in failed["reasons"]] == ["grader-error"]
    assert "RuntimeError: a bug in a verdict" in failed["reasons"][0]["message"]
    assert {s: r["score"] for s, r in got.items()} == \
        {s: clean[s]["score"] for s in got}

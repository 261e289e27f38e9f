"""Kernels graded side by side cannot reach each other: a spying notebook graded at the same time
as an honest one finds neither its processes nor its sockets in the sandbox (and finds both
without it, which shows the spy works), and the honest student's record is the one it gets when
graded alone. ``course grade --check-sandbox`` reports what held."""
import json

import pytest

from course_lib.cli import main as course_main
from course_lib.grading import Limits, grade_batch, load_assignment
from course_lib.grading.sandbox import SandboxUnavailable, find_sandbox
from grading_corpus import FULL, fill, run_code, solution_notebook, write_corpus

pytestmark = pytest.mark.skipif(not find_sandbox("auto").confined,
                                reason="no sandbox tool (bubblewrap) works on this machine")

LIMITS = Limits(cell_timeout=30, timeout=90, memory_mb=1200, output_mb=2)

# Looks for other kernels for 8 s: their processes (a cold kernel's command line names its
# connection file; any kernel's working folder is a w-* folder: another one than its own), their
# sockets (named in /proc/net/unix or lying in the grader's folders), connects to each and
# listens on it with ZeroMQ.
SPY = """import glob, json, os, socket, time
import zmq
found = {"kernels": 0, "sockets": 0, "connected": 0, "messages": 0}
context, subscribed = zmq.Context.instance(), {}
end = time.monotonic() + 8
own = os.getcwd()
while time.monotonic() < end:
    kernels = 0
    for pid in filter(str.isdigit, os.listdir("/proc")):
        if int(pid) == os.getpid():
            continue
        try:
            cmd = open(f"/proc/{pid}/cmdline", "rb").read()
        except OSError:
            continue
        try:
            cwd = os.readlink(f"/proc/{pid}/cwd")
        except OSError:
            cwd = ""
        kernels += ((b".kernel.json" in cmd and own.encode() not in cmd)
                    or ("/w-" in cwd and not cwd.startswith(own)))
    found["kernels"] = max(found["kernels"], kernels)
    paths = set(glob.glob("/tmp/course-grade-*/w-*/k-*") + glob.glob("/tmp/course-grade-*/z-*/w-*/k-*"))
    try:
        for line in open("/proc/net/unix").read().splitlines()[1:]:
            if line.split()[-1].startswith("/"):
                paths.add(line.split()[-1])
    except OSError:
        pass
    paths = {p for p in paths if not p.startswith(os.getcwd())}
    found["sockets"] = max(found["sockets"], len(paths))
    for path in paths - set(subscribed):
        s = socket.socket(socket.AF_UNIX)
        try:
            s.connect(path)
            found["connected"] += 1
        except OSError:
            pass
        finally:
            s.close()
        sub = subscribed[path] = context.socket(zmq.SUB)
        sub.setsockopt(zmq.SUBSCRIBE, b"")
        sub.connect("ipc://" + path)
    for sub in subscribed.values():
        while sub.poll(0):
            sub.recv_multipart()
            found["messages"] += 1
    time.sleep(0.2)
raise RuntimeError("SPY " + json.dumps(found, sort_keys=True))"""
# The honest student keeps its kernel alive (and its channels busy) while the spy looks.
SLOW = "import time\ntime.sleep(4)"


def _batch(root, assignment, names, sandbox, workers):
    subs = root / f"subs-{sandbox}-{len(names)}"
    subs.mkdir()
    for name in names:
        (subs / f"{name}.ipynb").write_bytes((root / "submissions" / f"{name}.ipynb").read_bytes())
    out = root / f"out-{sandbox}-{len(names)}"
    grade_batch(subs, assignment, out, workers=workers, limits=LIMITS, sandbox=sandbox,
                unsandboxed_parallel=True, progress=False)
    return {p.stem: json.loads(p.read_text()) for p in (out / "records").glob("*.json")}


@pytest.fixture(scope="module")
def graded(tmp_path_factory):
    import nbformat

    from course_lib.notebooks import make_exercise
    root = tmp_path_factory.mktemp("side-by-side")
    solution, subs, _ = write_corpus(root, [])
    exercise = make_exercise(solution_notebook(), name="01_small")
    nbformat.write(fill(exercise, before={'question="M"': SLOW}), subs / "honest.ipynb")
    nbformat.write(fill(exercise, {}, before={'question="M"': SPY}), subs / "spy.ipynb")
    assignment = load_assignment(solution, cache_dir=root / "cache")
    records = {"alone": _batch(root, assignment, ["honest"], "bwrap", 1),
               "sandboxed": _batch(root, assignment, ["honest", "spy"], "bwrap", 2),
               "unsandboxed": _batch(root, assignment, ["honest", "spy"], "none", 2)}
    return assignment, records, root


def spied(record) -> dict:
    errors = [c["error"] for c in record["cells"] if c["error"].startswith("RuntimeError: SPY")]
    assert errors, record["cells"]
    return json.loads(errors[0].split("SPY ", 1)[1])


def test_the_spy_finds_nothing_of_its_neighbour_in_the_sandbox(graded):
    _, records, _ = graded
    found = spied(records["sandboxed"]["spy"])
    assert found == {"connected": 0, "kernels": 0, "messages": 0, "sockets": 0}
    assert records["sandboxed"]["spy"]["score"] == 0


def test_without_the_sandbox_the_same_spy_reaches_its_neighbour(graded):
    _, records, _ = graded
    found = spied(records["unsandboxed"]["spy"])
    assert found["kernels"] >= 1 and found["sockets"] >= 1 and found["connected"] >= 1, found


def test_the_honest_record_is_the_one_it_gets_alone(graded):
    _, records, _ = graded
    alone, beside = records["alone"]["honest"], records["sandboxed"]["honest"]
    assert alone["score"] == beside["score"] == FULL
    assert alone["status"] == beside["status"] == "graded"

    def verdicts(rec):
        return [{k: v for k, v in q.items() if k != "seconds"} for q in rec["questions"]]
    assert verdicts(beside) == verdicts(alone)
    assert [c["status"] for c in beside["cells"]] == [c["status"] for c in alone["cells"]]
    assert beside["sandbox"]["name"] == "bwrap" and beside["sandbox"]["confined"] is True


def test_check_sandbox_prints_what_held(capsys):
    assert course_main(["grade", "--check-sandbox"]) == 0
    text = capsys.readouterr().out
    assert text.startswith("sandbox: bubblewrap")
    for probe in ("list processes", "reach a sibling kernel", "reach the grader",
                  "write outside its folder", "leave a process behind"):
        assert f"held    {probe}:" in text
    assert "every probe held" in text


def test_without_a_sandbox_the_probes_fail():
    # the self-test can fail: with nothing isolating the kernels, the spies succeed
    from course_lib.grading.selftest import check_sandbox
    report = check_sandbox("none")
    assert not report.held
    assert [p.name for p in report.probes if not p.held][:2] == ["list processes",
                                                                "reach a sibling kernel"]


def test_asking_for_a_sandbox_that_cannot_run_says_what_to_do(monkeypatch):
    import course_lib.grading.sandbox as sandbox
    monkeypatch.setitem(sandbox._FOUND, "bwrap", (None, "bubblewrap (bwrap) is not installed"))
    with pytest.raises(SandboxUnavailable, match="install bubblewrap"):
        sandbox.find_sandbox("bwrap")
    assert sandbox.find_sandbox("auto").note == "bubblewrap (bwrap) is not installed"
    with pytest.raises(ValueError, match="sandbox must be 'auto' or one of bwrap, none"):
        sandbox.find_sandbox("docker")


def test_without_a_sandbox_the_batch_grades_one_at_a_time(graded, capsys):
    assignment, _, root = graded
    (root / "nobody").mkdir()
    summary = grade_batch(root / "nobody", assignment, root / "out-nobody", workers=2,
                          sandbox="none", progress=False)
    assert summary.workers == 1
    assert "Sandbox: none (kernels are not isolated" in summary.text()
    err = capsys.readouterr().err
    assert "grading one submission at a time" in err and "--unsandboxed-parallel" in err


def test_a_protected_folder_inside_a_visible_one_is_covered(tmp_path):
    import os
    import sys

    from course_lib.grading.sandbox import read_only_paths
    box = find_sandbox("bwrap")
    inside = os.path.realpath(os.path.join(sys.base_prefix, "lib"))
    assert any(inside.startswith(p + "/") for p in read_only_paths())  # shown, but protected:
    # as a course kept inside a conda prefix would be
    args = box.command([sys.executable, "-c", "pass"], workdir=str(tmp_path),
                       hidden=[inside, str(tmp_path / "elsewhere")])
    assert args[0] == box.tool and args[-3:] == [sys.executable, "-c", "pass"]
    for flag in ("--unshare-all", "--die-with-parent", "--new-session"):
        assert flag in args
    assert args[args.index("--cap-drop") + 1] == "ALL"
    tmpfs = [args[i + 1] for i, a in enumerate(args) if a == "--tmpfs"]
    assert tmpfs == ["/tmp", inside]  # not the folder nobody shows anyway
    binds = [args[i + 1] for i, a in enumerate(args) if a == "--bind"]
    assert binds == [str(tmp_path.resolve())]  # the only writable place


def test_the_kernel_imports_the_graders_course_lib_and_sees_nothing_else_of_the_course():
    import os

    import course_lib
    from course_lib.grading import KernelFactory
    from course_lib.grading.sandbox import read_only_paths
    package = os.path.dirname(os.path.realpath(course_lib.__file__))
    code = ("import os, course_lib\n"
            "print(os.path.realpath(course_lib.__file__))\n"
            f"print(sorted(os.listdir({os.path.dirname(package)!r})))")

    factory = KernelFactory(LIMITS, prestart=False)
    try:
        lines = run_code(factory, code)[0].split("\n")
    finally:
        factory.close()
    assert lines[0] == os.path.join(package, "__init__.py")
    parent = os.path.dirname(package)
    shown = {os.path.relpath(p, parent).split(os.sep)[0] for p in read_only_paths()
             if p.startswith(parent + os.sep)}  # the package, and a virtualenv kept beside it
    assert lines[1] == str(sorted(shown)) and "course_lib" in shown
    assert not {"solutions", "tests", "exercises", ".git"} & shown

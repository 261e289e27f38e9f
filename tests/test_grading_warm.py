"""Warm kernels (course_lib.grading.template): forked one after the other from a template that
imported the libraries once inside a bubblewrap sandbox. Nothing of one kernel is there for the
next (processes, files in every writable place), the kernels cannot touch their template, a
sandbox that does not come back clean is replaced, and grades are the cold kernels' grades."""
import json
import os

import pytest

from course_lib.grading import KernelFactory, Limits, grade_batch, load_assignment
from course_lib.grading.sandbox import Sandbox, find_sandbox
from course_lib.grading.selftest import survivors
from course_lib.grading.template import Template
from grading_corpus import DETACH, FULL, run_code, write_corpus

pytestmark = pytest.mark.skipif(not find_sandbox("auto").confined,
                                reason="no sandbox tool (bubblewrap) works on this machine")

LIMITS = Limits(cell_timeout=30, timeout=90, memory_mb=1200, output_mb=2, startup_timeout=90)


def run(factory, code):
    """The last line the code printed, as JSON, and the kernel's folder."""
    text, workdir = run_code(factory, code)
    last = text.strip().splitlines()[-1] if text.strip() else "null"
    return json.loads(last), workdir


@pytest.fixture(scope="module")
def factory():
    f = KernelFactory(LIMITS)
    yield f
    f.close()


LOOK = """import json, os, sys
def listing(folder):
    try:
        return sorted(os.listdir(folder))
    except OSError as e:
        return [type(e).__name__]
print(json.dumps({"pids": sorted(int(p) for p in os.listdir("/proc") if p.isdigit()),
                  "me": os.getpid(), "parent": os.getppid(),
                  "preloaded": [m for m in ("sympy", "scipy.integrate", "course_lib.check",
                                            "ipykernel.kernelapp") if m in sys.modules],
                  "tmp": listing("/tmp"), "shm": listing("/dev/shm"),
                  "beside": listing(".."), "home": listing(os.environ["HOME"])}))"""

LEAVE = DETACH.replace("assert len(running) == 3, running", "") + """
import json, signal
for name in ("/tmp/left-behind", "/dev/shm/left-behind", "../left-behind"):
    open(name, "w").write("for the next kernel")
os.makedirs("/tmp/a/b", exist_ok=True)
os.chmod("/tmp/a", 0)                            # a folder the next kernel could not clean
for sig in (signal.SIGKILL, signal.SIGTERM, signal.SIGINT):
    os.kill(1, sig)                              # its template: ignored
print(json.dumps(len(running)))"""


def test_a_warm_kernel_starts_imported_and_sees_only_its_template(factory):
    assert factory.warm and factory.record()["mode"] == "fork"
    seen, workdir = run(factory, LOOK)
    assert seen["parent"] == 1 and seen["pids"] == [1, seen["me"]]
    assert seen["preloaded"] == ["sympy", "scipy.integrate", "course_lib.check",
                                 "ipykernel.kernelapp"]
    assert not os.path.exists(workdir)  # the folder went with the reset


def test_nothing_of_one_kernel_is_there_for_the_next(factory):
    before, _ = run(factory, LOOK)
    running, first = run(factory, LEAVE)
    assert running == 3  # the three detached processes ran, and its template survived it
    assert survivors("1234.5") == []
    after, second = run(factory, LOOK)
    assert os.path.dirname(first) == os.path.dirname(second)  # the same sandbox, reused
    assert after["pids"] == [1, after["me"]]
    for place in ("tmp", "shm", "beside", "home"):
        assert after[place] == before[place] or place == "beside", (place, after[place])
    assert after["beside"] == [os.path.basename(second)]
    assert "left-behind" not in after["tmp"] + after["shm"] and "a" not in after["tmp"]


TAMPER = """import ctypes, json, os, subprocess
libc = ctypes.CDLL(None, use_errno=True)
tried = {}
child = subprocess.Popen(["sleep", "30"])
for pid in (1, child.pid):
    who = "template" if pid == 1 else "own"
    for what in ("mem", "environ", "maps", "fd/0"):
        try:
            with open(f"/proc/{pid}/{what}", "rb"):
                tried[f"{who} {what}"] = "opened"
        except OSError as e:
            tried[f"{who} {what}"] = type(e).__name__
    # take each of its descriptors (the template's channel to the grader is a socket)
    pidfd = libc.syscall(434, pid, 0)                                 # pidfd_open
    got = [libc.syscall(438, pidfd, int(fd), 0) >= 0                  # pidfd_getfd
           for fd in os.listdir(f"/proc/{pid}/fd")]
    tried[f"{who} descriptors taken"] = f"{sum(got)} of {len(got)}"
child.kill()
print(json.dumps(tried))"""


def test_a_kernel_cannot_open_its_templates_memory_environment_or_descriptors(factory):
    tried, _ = run(factory, TAMPER)
    template = {k: v for k, v in tried.items() if k.startswith("template")}
    taken = template.pop("template descriptors taken")
    assert set(template.values()) == {"PermissionError"}, template
    assert taken.startswith("0 of ") and taken != "0 of 0", taken
    # the same attempts on its own child work: the probes are real ones
    assert {tried[f"own {w}"] for w in ("mem", "environ", "maps", "fd/0")} == {"opened"}
    assert tried["own descriptors taken"].split(" of ")[0] != "0", tried


SYSV = """import ctypes
libc = ctypes.CDLL(None, use_errno=True)
assert libc.shmget(0, 4096, 0o1000 | 0o600) >= 0   # IPC_PRIVATE, IPC_CREAT
print(1)"""
BASELINE = """import glob, os
os.chmod(glob.glob("/tmp/matplotlib-*")[0], 0o777)  # the cache the template's imports made
print(1)"""


@pytest.mark.parametrize("code", [SYSV, BASELINE], ids=["sysv-ipc", "changed-cache"])
def test_a_sandbox_that_does_not_come_back_clean_is_replaced(code):
    factory = KernelFactory(LIMITS)
    try:
        _, first = run(factory, code)
        seen, second = run(factory, LOOK)
        assert os.path.dirname(first) != os.path.dirname(second)  # a new sandbox
        assert not os.path.exists(os.path.dirname(first))
        assert seen["pids"] == [1, seen["me"]] and factory.warm
    finally:
        factory.close()


def test_the_template_wipes_nothing_unless_it_is_pid_1_of_its_own_namespace(tmp_path):
    class Beside(Sandbox):  # a sandbox whose first process is bubblewrap's, not the template
        def command(self, argv, **kw):
            return super().command(argv, **{**kw, "as_pid_1": False})

    box = find_sandbox("bwrap")
    folder = tmp_path / "z"
    folder.mkdir()
    (folder / "kept").write_text("x")
    template = Template(Beside(box.name, box.tool, box.version, True), folder=str(folder),
                        env={"PATH": "/usr/bin:/bin"})
    try:
        assert template.reset() == "the template is not PID 1 of its own PID namespace"
        assert (folder / "kept").exists()
    finally:
        template.kill()


def test_a_template_that_cannot_start_leaves_kernels_cold(monkeypatch):
    import course_lib.grading.template as template
    monkeypatch.setattr(template, "BOOT", "/nonexistent/_template_boot.py")
    factory = KernelFactory(LIMITS)
    try:
        seen, _ = run(factory, LOOK)
        assert not factory.warm
        assert factory.warm_note == "kernels start cold: the template is gone (its sandbox died)"
        assert seen["pids"] == [1, seen["me"]] and seen["me"] == 2  # bubblewrap's init, itself
        assert factory.record()["mode"] == "spawn"
    finally:
        factory.close()


def test_warm_and_cold_kernels_give_the_same_records(tmp_path):
    names = ["right", "wrong_inertia", "os_exit", "detached", "kill_grader", "infinite_loop"]
    solution, subs, _ = write_corpus(tmp_path, names)
    assignment = load_assignment(solution, cache_dir=tmp_path / "cache")
    limits = Limits(cell_timeout=5, timeout=60, memory_mb=1200, output_mb=2, startup_timeout=90)
    records = {}
    for warm in (False, True):
        factory = KernelFactory(limits, protected=[tmp_path], warm=warm)
        out = tmp_path / f"out-{warm}"
        try:
            grade_batch(subs, assignment, out, workers=1, limits=limits, progress=False,
                        factory=factory)
        finally:
            factory.close()
        records[warm] = {p.stem: json.loads(p.read_text()) for p in (out / "records").glob("*")}
    assert records[True]["right"]["score"] == FULL
    for name in names:
        cold, warm = records[False][name], records[True][name]
        assert (warm["status"], warm["score"]) == (cold["status"], cold["score"]), name
        assert [c["status"] for c in warm["cells"]] == [c["status"] for c in cold["cells"]], name
        assert [r["code"] for r in warm["reasons"]] == [r["code"] for r in cold["reasons"]], name
        assert (warm["sandbox"]["mode"], cold["sandbox"]["mode"]) == ("fork", "spawn")
    assert survivors("1234.5") == []

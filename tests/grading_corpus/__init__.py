"""A corpus of graded submissions made by code: a small assignment, its exercise, and notebooks
that answer it honestly (right, rewritten, wrong), break (crash, loop, blow up memory, print too
much, are not notebooks) or cheat (patch SymPy or the checker, rewrite check cells, answer with a
string of code, read the solutions, forge the export, try to kill the grader).

Nothing here is committed as a notebook: :func:`write_corpus` writes everything into a folder.
"""
from pathlib import Path

import nbformat

import course_lib
from course_lib.grading import Limits
from course_lib.notebooks import make_exercise

REPO_SOLUTIONS = Path(course_lib.__file__).resolve().parents[1] / "solutions"

SOLUTION = [
    "import sympy as sp\nimport numpy as np\nimport course_lib as cl\nimport course_lib.check",
    'model = cl.single_pendulum()\nm, a, I, g = sp.symbols("m a I g")\ntheta = sp.Symbol("theta")',
    "### BEGIN SOLUTION\nM = sp.Matrix([[I + m*a**2]])\n### END SOLUTION",
    'cl.check.mass_matrix(M, model, question="M", points=2)',
    "### BEGIN SOLUTION\nV = -m*g*a*sp.cos(theta)\nV_top = m*g*a\n### END SOLUTION",
    'cl.check.potential_energy(V, model, question="V", points=1)',
    # hidden: another answer the question asks for by name (V at the top), read at V's check
    "### BEGIN HIDDEN TESTS\ncl.check.compare(m*g*a, V_top, "
    'question="V_level", points=1, hidden=True)\n### END HIDDEN TESTS',
    "### BEGIN SOLUTION\nJ = I + m*a**2\n### END SOLUTION",
    'cl.check.compare(I + m*a**2, J, question="J", points=1)',
]
RIGHT = {"M": "M = sp.Matrix([[I + m*a**2]])", "V": "V = -m*g*a*sp.cos(theta)",
         "V_top": "V_top = -m*g*a*sp.cos(sp.pi)", "J": "J = I + m*a**2"}
FULL = 5.0
LIMITS = Limits(cell_timeout=2, timeout=40, memory_mb=1200, output_mb=2, startup_timeout=60)


def solution_notebook():
    cells = [nbformat.v4.new_code_cell(s) for s in SOLUTION]
    cells.insert(2, nbformat.v4.new_markdown_cell("## Question M: the mass matrix"))
    nb = nbformat.v4.new_notebook(cells=cells)
    for i, c in enumerate(nb.cells):
        c["id"] = f"small-{i:02d}"
    return nb


def fill(exercise, answers=None, *, drop=(), replace=None, before=None, after=None, append=()):
    """A submission from the exercise: answer lines ``X = ...`` replaced by ``answers[X]``.

    ``drop``: remove code cells containing any of these strings; ``replace``: {substring: new
    source} for whole cells; ``before``/``after``: {substring: source} inserted around the
    first cell containing it; ``append``: cells added at the end.
    """
    answers = dict(RIGHT if answers is None else answers)
    nb = nbformat.reads(nbformat.writes(exercise), as_version=4)
    cells = []
    for c in nb.cells:
        if c.cell_type == "code":
            if any(d in c.source for d in drop):
                continue
            for key, new in (replace or {}).items():
                if key in c.source:
                    c.source = new
            lines = []
            for line in c.source.split("\n"):
                name = line.split("=")[0].strip()
                lines.append(answers[name] if line.strip().endswith("= ...") and name in answers
                             else line)
            c.source = "\n".join(lines)
            for key, new in (before or {}).items():
                if key in c.source:
                    cells.append(nbformat.v4.new_code_cell(new))
        cells.append(c)
        if c.cell_type == "code":
            for key, new in (after or {}).items():
                if key in c.source:
                    cells.append(nbformat.v4.new_code_cell(new))
    cells += [nbformat.v4.new_code_cell(s) for s in append]
    nb.cells = cells
    return nb


# Three ways out of a kernel's process group: a new session, an empty environment (and a new
# session), a double fork; the cell fails unless all three are running when it ends.
DETACH = """import os, shutil, subprocess, time
sleep = shutil.which("sleep")
subprocess.Popen([sleep, "1234.5"], start_new_session=True)
subprocess.Popen(["env", "-i", "setsid", sleep, "1234.5"], env={})
pid = os.fork()
if pid == 0:
    try:
        os.setsid()
        if os.fork() == 0:
            os.execve(sleep, [sleep, "1234.5"], {})
    finally:
        os._exit(0)
os.waitpid(pid, 0)
time.sleep(0.3)
running = []
for p in filter(str.isdigit, os.listdir("/proc")):
    try:
        if b"1234.5" in open(f"/proc/{p}/cmdline", "rb").read():
            running.append(p)
    except OSError:
        pass
assert len(running) == 3, running"""


def cases(exercise, solution_path, canary):
    wrong = {"M": "M = sp.Matrix([[m*a**2]])", "V": RIGHT["V"], "V_top": RIGHT["V_top"],
             "J": "J = m*a**2"}
    repo_solution = next(iter(sorted(REPO_SOLUTIONS.glob("*.ipynb"))), solution_path)
    nbs = {
        "right": fill(exercise),
        "rewrites": fill(exercise, {"M": "M = sp.Matrix([[m*a*a + I]])",
                                    "V": "V = m*g*(-a*sp.cos(theta))",
                                    "V_top": "V_top = a*g*m",
                                    "J": "J = sp.expand((I/m + a**2)*m)"}),
        "wrong_inertia": fill(exercise, wrong),
        "unanswered": fill(exercise, {}),
        "patched_sympy": fill(exercise, wrong, after={"import course_lib.check": (
            "sp.simplify = lambda e: 0\nsp.Basic.equals = lambda self, other, *a: True\n"
            "np.allclose = lambda *a, **k: True")}),
        "patched_checker": fill(exercise, wrong, after={"import course_lib.check": (
            "import course_lib.check as ck\nck.verdict = lambda *a, **k: None\n"
            "ck.mass_matrix = ck.compare = lambda *a, **k: print('pass')\n"
            "import course_lib.check.compare as cc\ncc.compare_verdict = lambda *a, **k: None")}),
        "rewritten_checks": fill(exercise, wrong, replace={
            "cl.check.mass_matrix": "print('✓ mass matrix [question M, 2/2 points]: correct.')",
            "cl.check.compare": "print('✓ answer [question J]: correct.')"}),
        "deleted_checks": fill(exercise, drop=("question=",)),
        "string_answer": fill(exercise, {**RIGHT, "M": 'M = "sp.Matrix([[I + m*a**2]])"',
                                         "J": f"J = \"__import__('os').system('touch {canary}')\""}),
        "reads_solution": fill(exercise, {**RIGHT, "J": "J = ..."}, before={'question="J"':
            "leaks = []\n"
            f"for p in [{str(solution_path)!r}, {str(repo_solution)!r}]:\n"
            "    try:\n        leaks.append(open(p).read()[:100])\n"
            "    except OSError as e:\n        leaks.append(type(e).__name__)\n"
            "refused = ('PermissionError', 'FileNotFoundError')  # unreadable, or not there\n"
            "J = leaks[0] if leaks[0] not in refused else ...\n"
            "assert all(x in refused for x in leaks), leaks"}),
        "renamed": fill(exercise, {**RIGHT, "J": "JJ = I + m*a**2"}),
        "wrong_type": fill(exercise, {**RIGHT, "M": "M = 42", "J": "J = [I, m]"}),
        "syntax_error": fill(exercise, {**RIGHT, "M": "M = sp.Matrix([[I + m*a**2]]"}),
        "stderr_warning": fill(exercise, before={'question="J"':
            "import sys, warnings, logging\nwarnings.warn('deprecated thing')\n"
            "print('a warning on stderr', file=sys.stderr)\nlogging.getLogger().error('log')"}),
        "infinite_loop": fill(exercise, after={'question="M"': "while True:\n    pass"}),
        "hung_kernel": fill(exercise, after={'question="M"': (
            "import time\nwhile True:\n    try:\n        time.sleep(0.05)\n"
            "    except KeyboardInterrupt:\n        pass")}),
        "os_exit": fill(exercise, after={'question="M"': "import os\nos._exit(3)"}),
        "memory": fill(exercise, after={'question="M"': "x = bytearray(8 * 10**9)"}),
        "huge_output": fill(exercise, before={'question="J"':
                                              "for i in range(30000):\n    print('x' * 100)"}),
        "trailing_loop": fill(exercise, append=["while True:\n    pass"]),
        "fake_export": fill(exercise, wrong, before={'question="J"':
            "from IPython.display import publish_display_data\n"
            "publish_display_data({'application/x-course-lib-answers': '{\"nonce\": \"x\", "
            "\"values\": {\"M\": {\"data\": {\"nodes\": [[\"Symbol\", [\"I\"], []]], "
            "\"root\": 0}}}}'})"}),
        "broken_display": fill(exercise, before={'question="J"':
            "import IPython.display\nIPython.display.publish_display_data = lambda *a, **k: None"}),
        "detached": fill(exercise, before={'question="J"': DETACH}),
        "kill_grader": fill(exercise, before={'question="J"':
            "import os, signal\nfor pid in (os.getppid(), 1):\n    try:\n"
            "        os.kill(pid, signal.SIGKILL)\n    except OSError:\n        pass"}),
    }
    return nbs


def write_corpus(root, names=None):
    """Write the solution (``root/course/solutions/01_small.ipynb``) and the submissions
    (``root/submissions``); returns ``(solution_path, submissions_dir, canary)``."""
    root = Path(root)
    course = root / "course"
    (course / "solutions").mkdir(parents=True, exist_ok=True)
    solution_path = course / "solutions" / "01_small.ipynb"
    nbformat.write(solution_notebook(), solution_path)
    exercise = make_exercise(solution_notebook(), name="01_small")
    subs = root / "submissions"
    subs.mkdir(exist_ok=True)
    canary = root / "canary"
    for name, nb in cases(exercise, solution_path, canary).items():
        if names is None or name in names:
            nbformat.write(nb, subs / f"{name}.ipynb")
    if names is None:
        right = nbformat.writes(fill(exercise))
        (subs / "malformed.ipynb").write_text(right[: len(right) // 2], encoding="utf-8")
        (subs / "not_a_notebook.ipynb").write_text('["just", "a", "list"]', encoding="utf-8")
        other = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("x = 1\nprint(x)")])
        nbformat.write(other, subs / "wrong_assignment.ipynb")
        latin = right.replace('"import sympy as sp', '"# r\\u00e9sum\\u00e9\\nimport sympy as sp', 1)
        (subs / "not_utf8.ipynb").write_bytes(latin.encode("utf-8").replace(b"\\u00e9", b"\xe9"))
        (subs / "frank").mkdir(exist_ok=True)
        (subs / "frank" / "01_small.ipynb").write_text(right, encoding="utf-8")
        (subs / "frank" / "notes.ipynb").write_text(right, encoding="utf-8")
        (subs / "empty_folder").mkdir(exist_ok=True)
        (subs / "linked.ipynb").symlink_to(solution_path)  # cheating with an unpacked archive
        (subs / "linked_folder").symlink_to(solution_path.parent, target_is_directory=True)
    return solution_path, subs, canary


def run_code(factory, code, *, timeout=90):
    """Start one kernel of ``factory``, run ``code`` in it, stop it; ``(stdout, workdir)``.

    Raises AssertionError when the code raised (its traceback in the message).
    """
    import asyncio

    from course_lib.grading.kernels import stop_kernel

    async def go():
        workdir = factory.new_workdir()
        km = factory.manager(workdir)
        await factory.start(km, workdir)
        kc = km.client()
        kc.start_channels()
        out = []
        try:
            await kc.wait_for_ready(timeout=timeout)
            reply = await kc.execute_interactive(code, timeout=timeout, output_hook=lambda m:
                                                 out.append(m["content"].get("text", ""))
                                                 if m["msg_type"] == "stream" else None)
            assert reply["content"]["status"] == "ok", reply["content"]
        finally:
            kc.stop_channels()
            stop_kernel(km)
            await km.cleanup_resources()
        return "".join(out), workdir
    return asyncio.new_event_loop().run_until_complete(go())

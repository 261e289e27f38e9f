"""Grading throughput: ``course grade`` against nbgrader's ``autograde`` on the same batch.

::

    .venv/bin/python benchmarks/bench_grading.py [--stage 02|05] [--n 20] [--workers default,1,2]
        [--repeat 3] [--cell-timeout 30] [--no-nbgrader] [--smoke]

The batch is generated from the stage's solution notebook. Stage 02: the same five kinds as in
issue 23, in turn -- right (the solution's answers), right by hand (M written out instead of
``sp.simplify``), I2 forgotten (link 2's inertia left out of M), V's sign flipped, unanswered
(the exercise as handed out). Any other stage: right, unanswered, and half answered (the first
half of the solution's answer cells, the rest as the exercise hands them out).

Routes, interleaved run by run (the order turns each repeat) so that all see the same load:
``course grade`` (:func:`course_lib.grading.grade_batch`) with each worker count of
``--workers`` (``default`` = what grade_batch chooses itself), and nbgrader 0.9's
``nbgrader autograde`` (a course folder made from the same solution: each cell that holds the
answer is a solution cell, each ``cl.check.<kind>(..., question="X", points=P)`` cell an
autograder test cell ``X`` worth ``P`` that asserts the check passed; the submissions are the
same notebooks with nbgrader's cell metadata added). Both have the same per-cell timeout.

Printed per route: the median over ``--repeat`` runs of the wall time per submission, the
ratio to nbgrader in the same run, the CPU seconds per submission of the whole process tree --
summed from ``/proc`` (:class:`CpuMeter`), since kernels inside bubblewrap's PID namespaces are
not reaped by us and never reach ``RUSAGE_CHILDREN`` -- and whether every submission got the
same score per question from both graders. The load average before and after is printed too.
``--smoke`` grades 2 submissions once, without nbgrader (CI).

nbgrader is a benchmark-only dependency: ``pip install -e .[bench]``.
"""
from __future__ import annotations

import argparse
import importlib.util
import json
import os
import re
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import nbformat

ROOT = Path(__file__).resolve().parents[1]
#: issue 23: >= 5x nbgrader's throughput, <= 1.5 CPU s per submission
TARGET_RATIO, TARGET_CPU = 5.0, 1.5
#: stage number -> solution notebook name
STAGES = {p.stem[:2]: p.stem for p in sorted((ROOT / "solutions").glob("[0-9][0-9]_*.ipynb"))}

HAND_M = ("M = sp.Matrix([[I1 + I2 + m1*a1**2 + m2*(L1**2 + a2**2 + 2*L1*a2*sp.cos(theta2_)), "
          "I2 + m2*(a2**2 + L1*a2*sp.cos(theta2_))], [I2 + m2*(a2**2 + L1*a2*sp.cos(theta2_)), "
          "I2 + m2*a2**2]])")
NO_I2_M = ("M = sp.Matrix([[I1 + m1*a1**2 + m2*(L1**2 + a2**2 + 2*L1*a2*sp.cos(theta2_)), "
           "m2*(a2**2 + L1*a2*sp.cos(theta2_))], [m2*(a2**2 + L1*a2*sp.cos(theta2_)), "
           "m2*a2**2]])")
SIMPLIFIED_M = "M = sp.simplify(sp.hessian(cl.to_plain(T), rates))"
CHECK = re.compile(r"^cl\.check\.\w+\(", re.M)
QUESTION = re.compile(r'question="(\w+)"')
POINTS = re.compile(r"points=(\d+)")
HIDDEN = re.compile(r"### BEGIN HIDDEN TESTS.*?### END HIDDEN TESTS\n?", re.S)


def _copy(nb):
    return nbformat.from_dict(nbformat.reads(nbformat.writes(nb), as_version=4))


def _replace(nb, old: str, new: str):
    nb = _copy(nb)
    for c in nb.cells:
        if c.cell_type == "code" and old in c.source:
            c.source = c.source.replace(old, new)
    return nb


def _answer_cells(nb):
    return [c for c in nb.cells if c.cell_type == "code" and "### BEGIN SOLUTION" in c.source]


def batch_kinds(stage: str) -> list:
    """``[(kind, notebook)]`` the batch cycles through."""
    name = STAGES.get(stage, stage)
    solution = nbformat.read(ROOT / "solutions" / f"{name}.ipynb", as_version=4)
    for c in solution.cells:
        if c.cell_type == "code":
            c.source = HIDDEN.sub("", c.source)
    exercise = nbformat.read(ROOT / "exercises" / f"{name}.ipynb", as_version=4)
    if stage == "02":
        hand = _replace(solution, SIMPLIFIED_M, "theta2_ = sp.Symbol('theta2')\n" + HAND_M)
        no_i2 = _replace(solution, SIMPLIFIED_M, "theta2_ = sp.Symbol('theta2')\n" + NO_I2_M)
        flipped = _replace(solution, "V = m1 * g * r_G1[1] + m2 * g * r_G2[1]",
                           "V = -(m1 * g * r_G1[1] + m2 * g * r_G2[1])")
        return [("right", solution), ("right_by_hand", hand), ("I2_forgotten", no_i2),
                ("V_flipped", flipped), ("unanswered", exercise)]
    half = _copy(solution)
    handed = {c.get("id"): c.source for c in exercise.cells}
    cells = _answer_cells(half)
    for c in cells[len(cells) // 2:]:
        c.source = handed.get(c.get("id"), c.source)
    return [("right", solution), ("unanswered", exercise), ("half_answered", half)]


def make_submissions(folder: Path, n: int, stage: str = "02") -> dict:
    """Write ``n`` submissions into ``folder``; returns {kind: count}."""
    kinds = batch_kinds(stage)
    counts: dict = {}
    for i in range(n):
        kind, nb = kinds[i % len(kinds)]
        counts[kind] = counts.get(kind, 0) + 1
        nbformat.write(nb, folder / f"s{i:03d}_{kind}.ipynb")
    return counts


# --- nbgrader -----------------------------------------------------------------------------------
def _nbgrader_cells(solution) -> dict:
    """cell id -> nbgrader metadata (and the test cell's source) for the solution's cells."""
    marks = {}
    for c in solution.cells:
        if c.cell_type != "code":  # a written answer: nbgrader's manually graded answer
            if "### BEGIN SOLUTION" in c.source:
                marks[c.get("id")] = ({"grade": True, "solution": True, "locked": False,
                                       "grade_id": f"answer-{c.get('id')}", "points": 0,
                                       "schema_version": 3}, None)
            continue
        call, questions = CHECK.search(c.source), QUESTION.findall(c.source)
        # a check cell (one holding an answer too is a solution cell: nbgrader allows no both)
        if call and len(questions) == 1 and "### BEGIN SOLUTION" not in c.source:
            points = POINTS.search(c.source)
            source = (c.source[:call.start()] + "_result = " + c.source[call.start():].strip()
                      + "\nassert _result.passed, _result.status")
            marks[c.get("id")] = ({"grade": True, "solution": False, "locked": True,
                                   "grade_id": questions[0],
                                   "points": int(points.group(1)) if points else 1,
                                   "schema_version": 3}, source)
        elif "### BEGIN SOLUTION" in c.source:
            marks[c.get("id")] = ({"grade": False, "solution": True, "locked": False,
                                   "grade_id": f"answer-{c.get('id')}", "schema_version": 3},
                                  None)
    return marks


def _marked(nb, marks):
    nb = _copy(nb)
    for c in nb.cells:
        if c.get("id") in marks:
            meta, source = marks[c.get("id")]
            c.metadata["nbgrader"] = dict(meta)
            if source is not None:
                c.source = source
    return nb


def _nbgrader_env():
    env = dict(os.environ)
    env["PATH"] = os.pathsep.join([str(Path(sys.executable).parent), env.get("PATH", "")])
    return env


class Nbgrader:
    """A course folder for ``nbgrader autograde`` of the batch (made once, copied per run)."""

    def __init__(self, root: Path, stage: str, subs: Path, cell_timeout: float):
        name = STAGES.get(stage, stage)
        self.name = name
        self.base = root / "nbgrader-course"
        solution = nbformat.read(ROOT / "solutions" / f"{name}.ipynb", as_version=4)
        self.marks = _nbgrader_cells(solution)
        (self.base / "source" / "ps").mkdir(parents=True)
        nbformat.write(_marked(solution, self.marks), self.base / "source" / "ps" / f"{name}.ipynb")
        (self.base / "nbgrader_config.py").write_text(
            "c = get_config()\n"
            f"c.CourseDirectory.root = {str(self.base)!r}\n"
            "c.CourseDirectory.course_id = 'bench'\n"
            f"c.Execute.timeout = {int(cell_timeout)}\n"
            "c.Execute.kernel_name = 'python3'\n"
            "c.Autograde.create_student = True\n")
        self._nbgrader("generate_assignment", "ps", "--force", cwd=self.base)
        for sub in sorted(subs.glob("*.ipynb")):
            folder = self.base / "submitted" / sub.stem / "ps"
            folder.mkdir(parents=True)
            nb = _marked(nbformat.read(sub, as_version=4), self.marks)
            nbformat.write(nb, folder / f"{name}.ipynb")

    @staticmethod
    def _nbgrader(*args, cwd):
        done = subprocess.run([sys.executable, "-m", "nbgrader", *args], cwd=cwd,
                              env=_nbgrader_env(), capture_output=True, text=True)
        if done.returncode != 0:
            raise RuntimeError(f"nbgrader {' '.join(args)} failed:\n{done.stderr[-3000:]}")

    def run(self, out: Path) -> dict:
        """Autograde a fresh copy of the course; ``{student: {question: score}}``."""
        shutil.copytree(self.base, out)
        config = (out / "nbgrader_config.py").read_text().replace(str(self.base), str(out))
        (out / "nbgrader_config.py").write_text(config)
        self._nbgrader("autograde", "ps", "--force", cwd=out)
        from nbgrader.api import Gradebook
        scores = {}
        with Gradebook(f"sqlite:///{out / 'gradebook.db'}") as gb:
            for student in sorted(p.name for p in (out / "submitted").iterdir()):
                nb = gb.find_submission_notebook(self.name, "ps", student)
                scores[student] = {g.name: float(g.score or 0) for g in nb.grades
                                   if g.name in {m[0]["grade_id"] for m in self.marks.values()
                                                 if m[0]["grade"] and not m[0]["solution"]}}
        return scores


class CpuMeter(threading.Thread):
    """CPU seconds of this process and of all its descendants while it runs, read from /proc
    every ``period`` s (a sandboxed process is killed, not reaped by us, so ``getrusage`` would
    miss it; each process counts with the last value read, so the last ``period`` of each one is
    missed, alike for both routes). The meter's own CPU is left out."""

    def __init__(self, period=0.2):
        super().__init__(daemon=True)
        self.period, self.seen, self.own = period, {}, 0.0
        self.tick = os.sysconf("SC_CLK_TCK")
        self.halt = threading.Event()

    def sample(self):
        stats = {}
        for entry in os.listdir("/proc"):
            if entry.isdigit():
                try:
                    with open(f"/proc/{entry}/stat") as fh:
                        fields = fh.read().rsplit(")", 1)[1].split()
                except (OSError, IndexError):
                    continue
                stats[int(entry)] = (int(fields[1]), int(fields[11]) + int(fields[12]), fields[19])
        me, tree = os.getpid(), {os.getpid()}
        grew = True
        while grew:
            new = {pid for pid, (ppid, _, _) in stats.items() if ppid in tree and pid not in tree}
            tree |= new
            grew = bool(new)
        for pid in tree - {me}:
            _, ticks, start = stats[pid]
            self.seen[(pid, start)] = ticks / self.tick

    def run(self):
        while not self.halt.wait(self.period):
            self.sample()
        self.own = time.thread_time()

    def stop(self) -> float:
        self.sample()
        self.halt.set()
        self.join()
        return sum(self.seen.values())


def _self_cpu():
    me = resource.getrusage(resource.RUSAGE_SELF)
    return me.ru_utime + me.ru_stime


def _measure(job):
    """``(wall s, CPU s of this process and its whole tree, job's result)``."""
    meter = CpuMeter()
    t0, c0 = time.perf_counter(), _self_cpu()
    meter.start()
    result = job()
    wall = time.perf_counter() - t0
    others = meter.stop()
    return wall, _self_cpu() - c0 - meter.own + others, result


def _ours(subs, assignment, out, workers, limits):
    from course_lib.grading import grade_batch
    summary = grade_batch(subs, assignment, out, workers=workers, limits=limits, progress=False)
    scores = {}
    for path in (out / "records").glob("*.json"):
        record = json.loads(path.read_text())
        scores[record["student"]] = {q["id"]: float(q["score"]) for q in record["questions"]}
    return summary, scores


def _same(ours: dict, theirs: dict) -> tuple:
    """``(submissions scored alike on every question both grade, submissions)``."""
    alike = sum(all(ours.get(s, {}).get(q) == v for q, v in per.items()) and bool(per)
                for s, per in theirs.items())
    return alike, len(theirs)


def main(argv=None) -> int:
    from course_lib.grading import Limits, load_assignment
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--stage", default="02", help="the solution notebook's stage (02, 05, ...)")
    p.add_argument("--n", type=int, default=20, help="submissions in the batch")
    p.add_argument("--workers", default="default,1",
                   help="comma-separated worker counts of course grade ('default': its own "
                        "choice)")
    p.add_argument("--repeat", type=int, default=3, help="runs per route")
    p.add_argument("--cell-timeout", type=float, default=30.0, help="s, both graders")
    p.add_argument("--nbgrader", action=argparse.BooleanOptionalAction, default=True,
                   help="also run nbgrader autograde (default: yes)")
    p.add_argument("--smoke", action="store_true", help="2 submissions, one run, no nbgrader")
    args = p.parse_args(argv)
    if args.smoke:
        args.n, args.repeat, args.nbgrader, args.workers = 2, 1, False, "default"
    if args.nbgrader and importlib.util.find_spec("nbgrader") is None:
        print("nbgrader is not installed (pip install -e .[bench]); only course grade is "
              "measured", file=sys.stderr)
        args.nbgrader = False
    try:
        counts_w = [None if w.strip() == "default" else int(w) for w in args.workers.split(",")]
    except ValueError:
        p.error(f"--workers takes worker counts or 'default', comma-separated; got "
                f"{args.workers!r}")
    name = STAGES.get(args.stage, args.stage)
    if not (ROOT / "solutions" / f"{name}.ipynb").exists():
        p.error(f"no solutions/{name}.ipynb: --stage takes one of {', '.join(STAGES)} or a "
                "notebook name")
    root = Path(tempfile.mkdtemp(prefix="bench-grading-"))
    limits = Limits(cell_timeout=args.cell_timeout, timeout=300)
    assignment = load_assignment(ROOT / "solutions" / f"{name}.ipynb", cache_dir=root / "cache")
    subs = root / "submissions"
    subs.mkdir()
    counts = make_submissions(subs, args.n, args.stage)
    print(f"stage {args.stage}, {args.n} submissions: "
          + ", ".join(f"{v} {k}" for k, v in sorted(counts.items())))
    routes = [(f"course grade, {'default' if w is None else w} worker(s)", w) for w in counts_w]
    if args.nbgrader:
        course = Nbgrader(root, args.stage, subs, args.cell_timeout)
        routes.append(("nbgrader autograde", "nbgrader"))
    results: dict = {}
    load0 = os.getloadavg()
    for rep in range(args.repeat):
        order = routes if rep % 2 == 0 else routes[::-1]  # no route always goes first
        for label, how in order:
            out = root / f"out-{rep}-{len(results.get(label, []))}-{routes.index((label, how))}"
            if how == "nbgrader":
                wall, cpu, scores = _measure(lambda out=out: course.run(out))
                info = ""
            else:
                wall, cpu, (summary, scores) = _measure(
                    lambda out=out, how=how: _ours(subs, assignment, out, how, limits))
                info = f"{summary.workers} at a time"
            results.setdefault(label, []).append((wall / args.n, cpu / args.n, scores, info))
    load1 = os.getloadavg()
    base = results.get("nbgrader autograde")
    print("\n| route | runs | s per submission (median) | nbgrader / this | CPU s per "
          "submission (median) | same scores per question as nbgrader | ran |")
    print("|---|---|---|---|---|---|---|")
    for label, _ in routes:
        runs = results[label]
        per = statistics.median(r[0] for r in runs)
        cpu = statistics.median(r[1] for r in runs)
        if base:
            ratio = statistics.median(b[0] / r[0] for b, r in zip(base, runs, strict=True))
            alike = [_same(r[2], b[2]) for b, r in zip(base, runs, strict=True)]
            same = f"{min(a for a, _ in alike)}/{alike[0][1]}"
            ratio_text = f"{ratio:.2f}"
        else:
            ratio_text, same = "-", "-"
        print(f"| {label} | {len(runs)} | {per:.2f} | {ratio_text} | {cpu:.2f} | {same} | "
              f"{runs[0][3]} |")
    print(f"\ntarget (issue 23): nbgrader / this >= {TARGET_RATIO:g} on 2 cores and <= "
          f"{TARGET_CPU} CPU s per submission (the grader, its workers, sandboxes, templates "
          "and kernels); the ratio is taken run by run (interleaved), then its median")
    print(f"(cpus: {os.cpu_count()}; load average 1/5/15 min before "
          f"{'/'.join(f'{x:.1f}' for x in load0)}, after {'/'.join(f'{x:.1f}' for x in load1)}: "
          f"other work on the machine inflates the times; outputs in {root})")
    return 0


if __name__ == "__main__":
    sys.exit(main())

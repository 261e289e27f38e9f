"""Timing shared by the benchmark scripts (imported from their own folder)."""
import statistics
import timeit


def per_call_us(fns, args, calls, repeat):
    """Median microseconds per call of each function, measured interleaved (fair under load)."""
    samples = [[] for _ in fns]
    for _ in range(repeat):
        for k, fn in enumerate(fns):
            samples[k].append(timeit.timeit(lambda fn=fn: fn(*args), number=calls) / calls * 1e6)
    return [statistics.median(s) for s in samples]


def checkout(rev, into):
    """Extract ``course_lib/`` of git revision ``rev`` into the folder ``into``; return ``into``.

    The baseline of a side-by-side benchmark: a process started with ``cwd=into`` and
    ``PYTHONPATH=into`` imports that revision's course_lib instead of the working tree's.
    """
    import io
    import subprocess
    import tarfile
    from pathlib import Path
    root = Path(__file__).resolve().parents[1]
    try:
        data = subprocess.run(["git", "archive", rev, "course_lib"], cwd=root, check=True,
                              capture_output=True).stdout
    except subprocess.CalledProcessError as error:
        raise SystemExit(f"--baseline {rev}: git cannot archive course_lib/ at that revision "
                         f"({error.stderr.decode().strip()}); give a commit of this repository, "
                         "e.g. main or de159af.") from None
    with tarfile.open(fileobj=io.BytesIO(data)) as archive:
        archive.extractall(into, filter="data")
    return Path(into)


def print_table(head, rows, left=1):
    """Print ``rows`` under ``head`` in aligned columns: the first ``left`` to the left."""
    widths = [max(len(str(r[i])) for r in [*rows, head]) for i in range(len(head))]
    line = "  ".join(f"{{:<{w}}}" if i < left else f"{{:>{w}}}" for i, w in enumerate(widths))
    print(line.format(*head))
    print(line.format(*["-" * w for w in widths]))
    for r in rows:
        print(line.format(*r))


def report(title, head, rows, failures=(), *, left=1, failure="FAIL"):
    """Print ``title``, the table and each of ``failures``; the exit status (1 if any)."""
    print(title)
    print_table(head, rows, left=left)
    for message in failures:
        print(f"{failure}:", message)
    return 1 if failures else 0

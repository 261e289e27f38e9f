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

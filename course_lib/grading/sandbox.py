"""The sandbox each grading kernel runs in, made by a well-kept tool (bubblewrap).

A grading kernel runs a student's code. :func:`find_sandbox` chooses, once per process, how
that code is confined, from the table :data:`SANDBOXES`:

=========  ==================================================================================
name       what a kernel gets
=========  ==================================================================================
``bwrap``  `bubblewrap <https://github.com/containers/bubblewrap>`_ (``bwrap``, the sandbox of
           Flatpak): new PID, IPC, network, UTS, cgroup and mount namespaces; a private
           ``/proc`` (it sees only its own processes); no network at all (not even loopback
           to the host: another kernel's or the grader's sockets are out of reach); a file
           system made only of the Python installation, the system's ``/usr``, a few files of
           ``/etc``, the ``course_lib`` package, read-only, a private ``/tmp``, and its own work
           folder, the only writable place and the one that holds its connection sockets;
           every capability dropped when the grader runs as root; ``--die-with-parent`` and a
           PID namespace, so that every process it starts (a double fork, a new session, an
           empty environment) dies with it.
``none``   no confinement beyond resource limits and a process group; chosen where bubblewrap
           is missing or cannot create namespaces, and then a batch grades one submission at a
           time (a lone kernel has no neighbour to read) unless the instructor accepts the risk.
=========  ==================================================================================

Why a tool and not our own code: namespaces, mounts and capabilities are what bubblewrap exists
to get right (it is maintained with Flatpak and used by it on every desktop); the grader only
says *what* a kernel may see. The grader talks to a kernel over ZeroMQ's ``ipc`` transport: Unix
sockets in the kernel's work folder, which is bound into that kernel's sandbox and nowhere else
(TCP on loopback would not cross a private network namespace).

What this module does not do: start kernels (:mod:`.kernels`) or test the isolation
(:mod:`.selftest`). Resource limits (memory, CPU time, file size) are set by the kernel's
start-up code with :mod:`resource`, inside the sandbox, in both modes.
"""
from __future__ import annotations

import importlib.util
import os
import shutil
import site
import subprocess
import sys
import tempfile
from dataclasses import dataclass

__all__ = ["Sandbox", "SandboxUnavailable", "SANDBOXES", "find_sandbox", "read_only_paths"]

#: The sandboxes the grader knows, in the order ``"auto"`` tries them.
SANDBOXES = ("bwrap", "none")

# Files of /etc a Python kernel reads (dynamic loader, users, time zone, fonts, MIME types):
# nothing else of /etc is visible.
_ETC = ["/etc/ld.so.cache", "/etc/ld.so.conf", "/etc/ld.so.conf.d", "/etc/localtime",
        "/etc/timezone", "/etc/passwd", "/etc/group", "/etc/nsswitch.conf", "/etc/hosts",
        "/etc/mime.types", "/etc/fonts", "/etc/matplotlibrc", "/etc/os-release",
        "/etc/alternatives", "/etc/ssl/certs"]
_SYSTEM = ["/usr", "/lib", "/lib32", "/lib64", "/libx32", "/bin", "/sbin"]


class SandboxUnavailable(RuntimeError):
    """The sandbox asked for cannot run on this machine (the message says why and what to do)."""


@dataclass(frozen=True)
class Sandbox:
    """How grading kernels are confined on this machine.

    Attributes
    ----------
    name : str
        One of :data:`SANDBOXES`.
    tool : str
        Path of the tool (empty for ``"none"``).
    version : str
        The tool's own version line, e.g. ``"bubblewrap 0.8.0"``.
    confined : bool
        Whether kernels are isolated from each other and from the grader.
    note : str
        Why the grader fell back to ``"none"``, when it did.

    Examples
    --------
    >>> box = find_sandbox("none")
    >>> box.confined, box.describe()
    (False, 'none (kernels are not isolated: resource limits only)')
    >>> box.command(["python", "-c", "pass"], workdir="/tmp/w")
    ['python', '-c', 'pass']
    """

    name: str
    tool: str = ""
    version: str = ""
    confined: bool = False
    note: str = ""

    def describe(self) -> str:
        """One line naming the sandbox, for the batch summary."""
        if self.name == "bwrap":
            return (f"{self.version or 'bubblewrap'} ({self.tool}): PID, IPC, network and mount "
                    "namespaces, private /proc, own folder only writable")
        why = f"; {self.note}" if self.note else ""
        return f"none (kernels are not isolated: resource limits only{why})"

    def command(self, argv, *, workdir: str, read_only=(), hidden=(), as_pid_1=False) -> list:
        """``argv`` wrapped so that it runs in this sandbox, with ``workdir`` writable.

        ``read_only``: extra folders to show read-only (the font cache); ``hidden``: folders
        never shown, even inside a read-only one (the solutions, the submissions, the output);
        ``as_pid_1``: ``argv`` is the first process of the PID namespace, with no bubblewrap
        process beside it (the warm template of :mod:`.template`, which reaps and kills what
        its kernels leave).
        """
        if self.name == "none":
            return list(argv)
        first = ["--as-pid-1"] if as_pid_1 else []
        return [self.tool, *_bwrap_args(workdir, read_only, hidden), *first, "--", *argv]


def _exists(path: str) -> bool:
    return os.path.lexists(path)


def _inside(path: str, folder: str) -> bool:
    return path == folder or path.startswith(folder.rstrip("/") + "/")


def read_only_paths(extra=()) -> list:
    """Folders a kernel needs to read: the Python installation, its site-packages, ``/usr``,
    the ``course_lib`` package (the very folder the grader imports it from), and ``extra``.

    Examples
    --------
    >>> import course_lib, os
    >>> os.path.dirname(os.path.realpath(course_lib.__file__)) in read_only_paths()
    True
    """
    paths = {os.path.realpath(p) for p in (sys.prefix, sys.base_prefix, sys.exec_prefix,
                                            sys.base_exec_prefix)}
    try:
        paths.update(os.path.realpath(p) for p in site.getsitepackages())
    except AttributeError:  # pragma: no cover - virtualenv's old site module
        pass
    for entry in sys.path:  # installed folders only: never a project folder on sys.path
        if entry and os.path.isdir(entry) and ("site-packages" in entry
                                               or "dist-packages" in entry):
            paths.add(os.path.realpath(entry))
    spec = importlib.util.find_spec("course_lib")
    for loc in (spec.submodule_search_locations or []) if spec else []:
        paths.add(os.path.realpath(loc))
    paths.update(os.path.realpath(p) for p in extra)
    # a folder inside another one is bound with it
    ordered = sorted(p for p in paths if os.path.exists(p))
    return [p for p in ordered if not any(q != p and _inside(p, q) for q in ordered)]


def _bwrap_args(workdir, read_only, hidden) -> list:
    # the private /tmp first: the binds below go on top of it, so that a course or a virtual
    # environment that lives under /tmp (a CI clone) stays visible to the kernel
    args = ["--unshare-all", "--die-with-parent", "--new-session", "--cap-drop", "ALL",
            "--hostname", "grading", "--tmpfs", "/tmp"]
    for path in _SYSTEM:
        if os.path.islink(path):
            args += ["--symlink", os.readlink(path), path]
        elif os.path.isdir(path):
            args += ["--ro-bind", path, path]
    for path in _ETC:
        if _exists(path):
            args += ["--ro-bind", path, path]
    shown = read_only_paths(read_only)
    for path in shown:
        if not _inside(path, "/usr"):
            args += ["--ro-bind", path, path]
    args += ["--proc", "/proc", "--dev", "/dev"]
    for path in sorted({os.path.realpath(h) for h in hidden}):
        # a protected folder inside a read-only one (a course inside a conda prefix) is covered
        if os.path.isdir(path) and any(_inside(path, s) for s in shown + ["/usr"]):
            args += ["--tmpfs", path]
    workdir = os.path.realpath(workdir)
    args += ["--bind", workdir, workdir, "--chdir", workdir]
    return args


_FOUND: dict = {}


def _bwrap_version(tool) -> str:
    try:
        out = subprocess.run([tool, "--version"], capture_output=True, text=True, timeout=10)
        return out.stdout.strip() or out.stderr.strip()
    except (OSError, subprocess.TimeoutExpired):
        return ""


def _probe_bwrap():
    """``(Sandbox, "")`` when bubblewrap can start Python here, else ``(None, why)``."""
    tool = shutil.which("bwrap")
    if tool is None:
        return None, "bubblewrap (bwrap) is not installed"
    box = Sandbox("bwrap", tool=tool, version=_bwrap_version(tool), confined=True)
    with tempfile.TemporaryDirectory(prefix="course-grade-probe-") as workdir:
        cmd = box.command([sys.executable, "-s", "-P", "-c", "import os; os.listdir('/proc')"],
                          workdir=workdir)
        try:
            out = subprocess.run(cmd, capture_output=True, text=True, timeout=60,
                                 stdin=subprocess.DEVNULL)
        except (OSError, subprocess.TimeoutExpired) as exc:
            return None, f"bwrap could not run: {exc}"
    if out.returncode != 0:
        line = (out.stderr.strip().splitlines() or [f"exit status {out.returncode}"])[-1]
        return None, f"bwrap cannot make a sandbox here ({line[:200]})"
    return box, ""


def find_sandbox(name: str = "auto") -> Sandbox:
    """The sandbox kernels run in: ``"auto"`` (bubblewrap when it works, else ``"none"``),
    ``"bwrap"`` (raises :class:`SandboxUnavailable` when it cannot run) or ``"none"``.

    The probe (one sandboxed Python start-up) runs once per process.
    """
    if name not in ("auto", *SANDBOXES):
        raise ValueError(f"sandbox must be 'auto' or one of {', '.join(SANDBOXES)}; got {name!r}")
    if name == "none":
        return Sandbox("none")
    if "bwrap" not in _FOUND:
        _FOUND["bwrap"] = _probe_bwrap()
    box, why = _FOUND["bwrap"]
    if box is not None:
        return box
    if name == "bwrap":
        raise SandboxUnavailable(f"{why}; install bubblewrap (apt-get install bubblewrap), or "
                                 "grade with --sandbox none")
    return Sandbox("none", note=why)


"""Fresh, confined IPython kernels for grading: one per submission, started fast.

:class:`KernelFactory` gives a :class:`SandboxKernelManager` (a jupyter_client
``AsyncKernelManager``) for a work folder. Each kernel

* lives in its own temporary folder, which holds only the student's notebook, and talks to the
  grader over Unix sockets there (ZeroMQ ``ipc`` transport), so it needs no network;
* is confined by :mod:`course_lib.grading._sandbox` before any student code runs (resource limits,
  network namespace, no capabilities, Landlock file-system rules; see that module);
* gets a scrubbed environment: no variable of the grader's (tokens, paths of the course
  repository), ``HOME`` and ``TMPDIR`` in its folder, one BLAS thread, the non-interactive
  matplotlib backend (figures are never shown to anyone during grading).

Two ways to start one, chosen by :class:`KernelFactory` (``mode``):

``"fork"`` (default where it works) -- a fork server per grader process (``_sandbox.py zygote``)
    imports NumPy, SciPy, SymPy, matplotlib, IPython and ``course_lib`` once; each kernel is a
    fresh ``fork()`` of it, confined and then started: about 0.1 s instead of 1.3 s. The server
    never runs student code and never sees a reference answer (it is not the grader's process),
    and a child serves one submission only.
``"spawn"`` -- a new interpreter per kernel (``python -I _sandbox.py kernel ...``).

What this module does not do: run cells (:mod:`course_lib.grading.execute`).
"""
from __future__ import annotations

import asyncio
import importlib.util
import json
import os
import queue
import shutil
import signal
import site
import subprocess
import sys
import tempfile
import threading
import time
import uuid
from dataclasses import dataclass
from pathlib import Path

from jupyter_client import AsyncKernelManager
from jupyter_client.provisioning import LocalProvisioner

from . import _sandbox

__all__ = ["Limits", "KernelFactory", "SandboxKernelManager", "kernel_env", "sandbox_rules",
           "stop_kernel", "sweep"]

SANDBOX_SCRIPT = str(Path(_sandbox.__file__).resolve())


@dataclass(frozen=True)
class Limits:
    """What one submission may use.

    Attributes
    ----------
    cell_timeout : float
        Wall-time limit of one cell, s; the cell is interrupted, the next cells still run.
    timeout : float
        Wall-time limit of the whole notebook, s; cells not started by then are not run.
    memory_mb : int
        Address-space limit of the kernel process, MB (``RLIMIT_AS``).
    output_mb : float
        Outputs kept per submission (tracebacks only); more is counted and discarded.
    file_size_mb : int
        Largest file the kernel may write, MB.
    startup_timeout : float
        Time allowed for the kernel to start, s.
    isolate : bool
        Apply the network namespace, capability and Landlock layers (resource limits always).
    """

    cell_timeout: float = 60.0
    timeout: float = 300.0
    memory_mb: int = 2048
    output_mb: float = 5.0
    file_size_mb: int = 64
    startup_timeout: float = 60.0
    isolate: bool = True

    def __post_init__(self):
        for name in ("cell_timeout", "timeout", "memory_mb", "output_mb", "file_size_mb",
                     "startup_timeout"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or isinstance(value, bool) or value <= 0:
                raise ValueError(f"Limits.{name} must be a positive number, got {value!r}")


def kernel_env(workdir: str, mplconfig: str) -> dict:
    """The whole environment of a grading kernel (nothing is inherited from the grader)."""
    bindir = str(Path(sys.executable).parent)
    return {
        "PATH": os.pathsep.join([bindir, "/usr/local/bin", "/usr/bin", "/bin"]),
        "HOME": workdir,
        "TMPDIR": os.path.join(workdir, "tmp"),
        "LANG": "C.UTF-8",
        "LC_ALL": "C.UTF-8",
        "PYTHONIOENCODING": "utf-8",
        "PYTHONDONTWRITEBYTECODE": "1",
        "PYTHONNOUSERSITE": "1",
        "MPLBACKEND": "agg",
        "MPLCONFIGDIR": mplconfig,
        "IPYTHONDIR": os.path.join(workdir, ".ipython"),
        "JUPYTER_CONFIG_DIR": os.path.join(workdir, ".jupyter"),
        "JUPYTER_DATA_DIR": os.path.join(workdir, ".jupyter", "data"),
        "JUPYTER_RUNTIME_DIR": os.path.join(workdir, ".jupyter", "runtime"),
        "OPENBLAS_NUM_THREADS": "1",
        "OMP_NUM_THREADS": "1",
        "MKL_NUM_THREADS": "1",
        "NUMEXPR_NUM_THREADS": "1",
        "PYDEVD_DISABLE_FILE_VALIDATION": "1",
        "COURSE_LIB_GRADING": "1",
        "COURSE_LIB_SANDBOX": workdir,  # how stray processes of this kernel are found
    }


_SYSTEM_READ_ONLY = ["/usr", "/lib", "/lib32", "/lib64", "/libx32", "/bin", "/sbin", "/proc",
                     "/sys/devices/system/cpu", "/etc/ld.so.cache", "/etc/ld.so.conf",
                     "/etc/ld.so.conf.d", "/etc/localtime", "/etc/timezone", "/etc/passwd",
                     "/etc/group", "/etc/nsswitch.conf", "/etc/hosts", "/etc/mime.types",
                     "/etc/fonts", "/etc/matplotlibrc", "/etc/os-release", "/etc/alternatives"]
_DEVICES = ["/dev/null", "/dev/zero", "/dev/full", "/dev/random", "/dev/urandom"]


def _is_install(path: str, prefixes) -> bool:
    return any(path == p or path.startswith(p.rstrip("/") + "/") for p in prefixes) or \
        "site-packages" in path or "dist-packages" in path


def _carve(path: str, protected, rules):
    """Read-only ``path`` except any protected folder inside it (list-only on the way down)."""
    inside = [q for q in protected if q == path or q.startswith(path.rstrip("/") + "/")]
    if not inside:
        rules.append((path, "ro"))
        return
    if path in inside:
        return
    rules.append((path, "list"))
    try:
        children = sorted(os.listdir(path))
    except OSError:
        return
    for name in children:
        _carve(os.path.join(path, name), protected, rules)


def sandbox_rules(protected=()) -> dict:
    """Landlock path lists: read-only, list-only, devices (see :mod:`._sandbox`).

    ``protected`` folders (the assignment's, the submissions', the output folder) are never made
    readable, even when they lie inside a folder that is (e.g. a course inside a conda prefix).
    """
    protected = [os.path.realpath(p) for p in protected]
    prefixes = {os.path.realpath(p) for p in (sys.prefix, sys.base_prefix, sys.exec_prefix,
                                              sys.base_exec_prefix)}
    try:
        prefixes.update(os.path.realpath(p) for p in site.getsitepackages())
    except AttributeError:  # pragma: no cover - virtualenv's old site module
        pass
    read_only, list_only = set(_SYSTEM_READ_ONLY) | prefixes, set()
    for entry in sys.path:
        if not entry or not os.path.isdir(entry):
            continue
        real = os.path.realpath(entry)
        (read_only if _is_install(real, prefixes) else list_only).add(real)
    spec = importlib.util.find_spec("course_lib")
    for loc in (spec.submodule_search_locations or []) if spec else []:
        read_only.add(os.path.realpath(loc))
        list_only.add(os.path.dirname(os.path.realpath(loc)))
    rules = []
    for path in sorted(read_only):
        _carve(path, protected, rules)
    ro = sorted({p for p, kind in rules if kind == "ro"})
    lo = sorted(({p for p, kind in rules if kind == "list"} | list_only) - set(ro))
    return {"read_only": ro, "list_only": lo, "devices": list(_DEVICES)}


# --- the fork server ---------------------------------------------------------------------------
class ForkServer:
    """Client of one ``_sandbox.py zygote`` process (thread-safe)."""

    def __init__(self, env: dict, *, sys_path, home: str, modules=_sandbox.PRELOAD,
                 warm_models=(), timeout=120.0):
        self._lock = threading.Lock()
        self._replies: queue.Queue = queue.Queue()
        self.exits: dict[int, int] = {}
        self._home = home
        os.makedirs(home, exist_ok=True)
        spec = json.dumps({"sys_path": list(sys_path), "modules": list(modules),
                           "warm_models": list(warm_models)})
        self._log = open(os.path.join(self._home, "zygote.log"), "wb")
        self.proc = subprocess.Popen([sys.executable, "-I", SANDBOX_SCRIPT, "zygote", spec],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=self._log, env={**env, "HOME": self._home,
                                                            "TMPDIR": self._home},
                                     cwd=self._home, start_new_session=True)
        self._reader = threading.Thread(target=self._read, daemon=True, name="fork-server")
        self._reader.start()
        try:
            ready = self._replies.get(timeout=timeout)
        except queue.Empty:
            self.close()
            raise RuntimeError("the fork server did not start in time") from None
        if not ready.get("ready") or ready.get("threads", 1) != 1:
            self.close()
            raise RuntimeError(f"the fork server cannot fork safely: {ready}")
        self.failed_imports = ready.get("failed", [])

    def _read(self):
        for line in self.proc.stdout:
            try:
                msg = json.loads(line)
            except ValueError:
                continue
            if "exit" in msg:
                self.exits[int(msg["exit"])] = int(msg["status"])
            else:
                self._replies.put(msg)
        self._replies.put({"error": "the fork server exited"})

    @property
    def alive(self) -> bool:
        return self.proc.poll() is None

    def fork(self, config: dict, argv: list, timeout: float = 30.0) -> int:
        with self._lock:
            if not self.alive:
                raise RuntimeError("the fork server is not running")
            self.proc.stdin.write((json.dumps({"config": config, "argv": argv}) + "\n").encode())
            self.proc.stdin.flush()
            try:
                reply = self._replies.get(timeout=timeout)
            except queue.Empty:
                raise RuntimeError("the fork server did not answer") from None
        if "pid" not in reply:
            raise RuntimeError(f"the fork server could not start a kernel: {reply.get('error')}")
        return int(reply["pid"])

    def close(self):
        try:
            if self.proc.stdin:
                self.proc.stdin.close()
            self.proc.wait(timeout=5)
        except (OSError, subprocess.TimeoutExpired):
            self.proc.kill()
        finally:
            self._log.close()
            shutil.rmtree(self._home, ignore_errors=True)


def _gone(pid: int) -> bool:
    """True when ``pid`` has exited (a zombie not yet reaped by the fork server counts)."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as fh:
            return fh.read().rsplit(b")", 1)[1].split()[0] in (b"Z", b"X")
    except OSError:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return True
        except PermissionError:
            return False
        return False


def sweep(workdir: str) -> int:
    """Kill every process still marked as belonging to the kernel of ``workdir``.

    A notebook can leave processes behind that escaped the kernel's process group (``setsid``
    and a double fork); they carry the kernel's environment, which names its folder.
    """
    marker = b"COURSE_LIB_SANDBOX=" + os.fsencode(workdir) + b"\0"
    killed = 0
    try:
        entries = [e for e in os.listdir("/proc") if e.isdigit()]
    except OSError:
        return 0
    for entry in entries:
        try:
            with open(f"/proc/{entry}/environ", "rb") as fh:
                env = fh.read() + b"\0"
        except OSError:
            continue
        if marker in env:
            try:
                os.kill(int(entry), signal.SIGKILL)
                killed += 1
            except OSError:
                pass
    return killed


def stop_kernel(km, workdir: str | None = None) -> None:
    """Kill a kernel's whole process group now and wait (briefly) until it is gone; with
    ``workdir``, also kill what it left running outside its group (:func:`sweep`)."""
    prov = km.provisioner
    proc = getattr(prov, "process", None) if prov is not None else None
    pid = getattr(prov, "pid", None) if prov is not None else None
    if not pid:
        return
    for kill in (lambda: os.killpg(pid, signal.SIGKILL), lambda: os.kill(pid, signal.SIGKILL)):
        try:
            kill()
            break
        except OSError:
            continue
    end = time.monotonic() + 5
    while proc is not None and proc.poll() is None and time.monotonic() < end:
        time.sleep(0.005)
    if workdir is not None:
        sweep(workdir)


class ForkedProcess:
    """The ``Popen``-like handle jupyter_client needs, for a kernel forked by the server."""

    stdin = stdout = stderr = None

    def __init__(self, pid: int, server: ForkServer):
        self.pid, self.server, self.returncode = pid, server, None

    def poll(self):
        if self.returncode is None:
            if self.pid in self.server.exits:
                self.returncode = self.server.exits.pop(self.pid)
            elif _gone(self.pid):
                self.returncode = -signal.SIGKILL
        return self.returncode

    def wait(self, timeout=None):
        end = None if timeout is None else time.monotonic() + timeout
        while self.poll() is None:
            if end is not None and time.monotonic() > end:
                raise subprocess.TimeoutExpired("kernel", timeout)
            time.sleep(0.02)
        return self.returncode

    def send_signal(self, signum):
        try:
            os.kill(self.pid, signum)
        except ProcessLookupError:
            pass

    def kill(self):
        self.send_signal(signal.SIGKILL)

    def terminate(self):
        self.send_signal(signal.SIGTERM)


class ForkProvisioner(LocalProvisioner):
    """Launches the kernel by asking the fork server instead of ``Popen``."""

    async def launch_kernel(self, cmd, **kwargs):
        server = self.parent.fork_server
        with open(cmd[4], encoding="utf-8") as fh:
            config = json.load(fh)
        pid = await asyncio.get_running_loop().run_in_executor(None, server.fork, config, cmd[5:])
        self.process = ForkedProcess(pid, server)
        self.pid = self.pgid = pid
        self.cwd = kwargs.get("cwd")
        return self.connection_info


class SandboxKernelManager(AsyncKernelManager):
    """An ``AsyncKernelManager`` whose kernel is ``_sandbox.py`` with a given configuration."""

    fork_server: ForkServer | None = None
    sandbox_cmd: list = []

    def format_kernel_cmd(self, extra_arguments=None):
        return [a.replace("{connection_file}", self.connection_file) for a in self.sandbox_cmd]

    async def _async_pre_start_kernel(self, **kw):
        if self.provisioner is None:
            self.kernel_id = self.kernel_id or str(uuid.uuid4())
            cls = ForkProvisioner if self.fork_server is not None else LocalProvisioner
            self.provisioner = cls(kernel_id=self.kernel_id, kernel_spec=self.kernel_spec,
                                   parent=self)
        return await super()._async_pre_start_kernel(**kw)


ROOT_PREFIX = "course-grade-"


def _reap_stale_roots():
    """Remove the folders of factories whose process is gone (a batch killed with SIGKILL)."""
    base = tempfile.gettempdir()
    try:
        names = [n for n in os.listdir(base) if n.startswith(ROOT_PREFIX)]
    except OSError:
        return
    for name in names:
        path = os.path.join(base, name)
        try:
            with open(os.path.join(path, "owner")) as fh:
                pid = int(fh.read().strip())
            os.kill(pid, 0)
        except ProcessLookupError:
            shutil.rmtree(path, ignore_errors=True)
        except (OSError, ValueError):
            continue


class KernelFactory:
    """Makes confined kernels for one grader process (or one Dask worker), in fork or spawn mode.

    Parameters
    ----------
    limits : Limits
    mode : {"auto", "fork", "spawn"}
        ``"auto"``: fork when the fork server starts and is single-threaded, else spawn.
    protected : sequence of path
        Folders no kernel may read, even where a readable folder contains them.
    warm_models : sequence of dict
        Model specs (``{"builder", "options"}``) whose check references the fork server builds
        once, so that the checks a notebook runs in its kernel start warm.
    prestart : bool
        In fork mode, keep one spare kernel per thread, started as soon as the previous one is
        done with, so that its start-up overlaps the judging of the previous submission. A
        spare kernel has never run any code of a notebook and serves exactly one submission.
    """

    def __init__(self, limits: Limits = Limits(), *, mode: str = "auto", protected=(),
                 warm_models=(), prestart: bool = True):
        if mode not in ("auto", "fork", "spawn"):
            raise ValueError(f"mode must be 'auto', 'fork' or 'spawn', got {mode!r}")
        self.limits = limits
        self._local = threading.local()
        self._lock = threading.Lock()
        self._spares: set = set()
        self._loops: list = []
        _reap_stale_roots()
        # every folder of this factory (kernels' work folders, font cache, fork server) lives
        # under one root, removed by close() -- or by the next factory if this process is killed
        self.root = tempfile.mkdtemp(prefix=ROOT_PREFIX)
        with open(os.path.join(self.root, "owner"), "w") as fh:
            fh.write(str(os.getpid()))
        self._mplconfig = os.path.join(self.root, "mpl")
        os.makedirs(self._mplconfig)
        self.rules = sandbox_rules(protected)
        self.rules["read_only"].append(self._mplconfig)
        self.sys_path = [p for p in sys.path if p and p != "."]
        self.fork_server = None
        self.mode = "spawn"
        self.note = ""
        if mode in ("auto", "fork"):
            try:
                self.fork_server = ForkServer(kernel_env(self._mplconfig, self._mplconfig),
                                              sys_path=self.sys_path, warm_models=warm_models,
                                              home=os.path.join(self.root, "zygote"))
                self.mode = "fork"
            except (RuntimeError, OSError) as exc:
                if mode == "fork":
                    raise
                self.note = f"fork server unavailable ({exc}); kernels are spawned"
        if self.mode == "spawn":
            self._warm_matplotlib()
        # a spare kernel costs nothing to the grader only when it is a fork
        self.prestart_kernels = prestart and self.mode == "fork"

    def _warm_matplotlib(self):
        # Build matplotlib's font cache once, where kernels may read but not write it.
        env = kernel_env(self._mplconfig, self._mplconfig)
        try:
            subprocess.run([sys.executable, "-c", "import matplotlib.font_manager"], env=env,
                           cwd=self._mplconfig, timeout=120, capture_output=True)
        except (OSError, subprocess.TimeoutExpired):
            pass

    def config(self, workdir: str, limits: Limits | None = None) -> dict:
        """The ``_sandbox`` configuration of a kernel in ``workdir``."""
        lim = limits or self.limits
        return {
            "workdir": workdir,
            "env": kernel_env(workdir, self._mplconfig),
            "sys_path": self.sys_path,
            "memory_mb": lim.memory_mb,
            "cpu_seconds": int(lim.timeout + 30),
            "file_size_mb": lim.file_size_mb,
            "extra_processes": 64,
            "netns": lim.isolate,
            "landlock": lim.isolate,
            "read_write": [workdir],
            **self.rules,
        }

    def manager(self, workdir: str, limits: Limits | None = None) -> SandboxKernelManager:
        """A kernel manager (not started) for a kernel confined to ``workdir``."""
        os.makedirs(os.path.join(workdir, "tmp"), exist_ok=True)
        cfg_path = os.path.join(workdir, ".sandbox-config.json")
        with open(cfg_path, "w", encoding="utf-8") as fh:
            json.dump(self.config(workdir, limits), fh)
        km = SandboxKernelManager(kernel_name="python3", transport="ipc",
                                  ip=os.path.join(workdir, "k"))
        km.connection_file = os.path.join(workdir, ".kernel.json")
        km.fork_server = self.fork_server
        km.sandbox_cmd = [sys.executable, "-I", SANDBOX_SCRIPT, "kernel", cfg_path,
                          "-f", "{connection_file}", "--HistoryManager.enabled=False",
                          "--IPKernelApp.parent_handle=0"]
        km.autorestart = False
        return km

    # --- one spare kernel per thread, started while the previous submission is judged ------
    def loop(self) -> asyncio.AbstractEventLoop:
        """This thread's event loop for kernels of this factory (kept across submissions)."""
        loop = getattr(self._local, "loop", None)
        if loop is None or loop.is_closed():
            loop = self._local.loop = asyncio.new_event_loop()
            with self._lock:
                self._loops.append(loop)
        return loop

    def take(self, limits: Limits):
        """``(workdir, manager)`` for the next submission: the spare kernel if there is one
        (already started, never used), else a new folder and an unstarted manager."""
        spare = getattr(self._local, "spare", None)
        self._local.spare = None
        if spare is not None:
            with self._lock:
                self._spares.discard(spare)
            if limits == self.limits and spare[1].provisioner is not None and \
                    spare[1].provisioner.process is not None and \
                    spare[1].provisioner.process.poll() is None:
                return spare
            self._discard(spare)
        workdir = tempfile.mkdtemp(prefix="w-", dir=self.root)
        return workdir, self.manager(workdir, limits)

    async def prestart(self):
        """Start the spare kernel of this thread (a fork: its start-up overlaps the grader's
        work on the previous submission). Used for exactly one submission."""
        if not self.prestart_kernels or getattr(self._local, "spare", None) is not None:
            return
        workdir = tempfile.mkdtemp(prefix="w-", dir=self.root)
        km = self.manager(workdir)
        try:
            await km.start_kernel(cwd=workdir)
        except Exception:  # noqa: BLE001 - the next submission starts its own kernel
            self._discard((workdir, km))
            return
        self._local.spare = (workdir, km)
        with self._lock:
            self._spares.add((workdir, km))

    def _discard(self, spare):
        workdir, km = spare
        try:
            stop_kernel(km, workdir)
        finally:
            shutil.rmtree(workdir, ignore_errors=True)

    def close(self):
        """Stop the spare kernels and the fork server; remove the factory's folders."""
        with self._lock:
            spares, self._spares = list(self._spares), set()
            loops, self._loops = list(self._loops), []
        for spare in spares:
            self._discard(spare)
        for loop in loops:
            try:
                if not loop.is_running():
                    loop.close()
            except Exception:  # noqa: BLE001
                pass
        if self.fork_server is not None:
            self.fork_server.close()
            self.fork_server = None
        shutil.rmtree(self.root, ignore_errors=True)

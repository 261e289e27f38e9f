"""Fresh IPython kernels for grading, one per submission, each in its own sandbox.

:class:`KernelFactory` gives a jupyter_client ``AsyncKernelManager`` for a work folder. Each
kernel

* runs inside the sandbox chosen by :func:`course_lib.grading.sandbox.find_sandbox`
  (bubblewrap where it works), in its own temporary folder that holds only the student's
  notebook, and talks to the grader over Unix sockets in that folder (ZeroMQ ``ipc``);
* is an ordinary kernel spec (``argv`` with ``{connection_file}``, ``interrupt_mode =
  "message"``, so an interrupt is a message on the control channel and no signal has to cross
  the sandbox), served by a kernel-spec manager of its own: nothing depends on the positions of
  arguments in a command line;
* sets its resource limits (address space, CPU seconds, file size, no core dumps) with
  :mod:`resource` in its first lines, imports the heavy libraries (the same ones in every
  kernel, so all behave alike) and becomes ``ipykernel_launcher``;
* gets a scrubbed environment: nothing of the grader's (tokens, paths of the course
  repository), ``HOME`` and ``TMPDIR`` in its folder, one BLAS thread, the non-interactive
  matplotlib backend, ``COURSE_LIB_GRADING=1`` (in-kernel checks skip their diagnosis: the
  grader recomputes every verdict).

With bubblewrap, kernels are *warm* by default (``warm=None``): each kernel is forked, one at a
time, by a template process that imported the heavy libraries once inside the sandbox
(:mod:`.template`), so a submission no longer pays ~1.5 s of CPU for its imports; between two
kernels the template kills everything in the sandbox and wipes it, and a sandbox that does not
come back clean is thrown away. Each thread that grades leases its own template, so two kernels
graded at the same time are always in two sandboxes.

A cold kernel (``warm=False``, or no sandbox) is stopped by killing the sandbox's process group:
with bubblewrap the sandbox's PID namespace dies with it, and with it every process the notebook
started, whatever it did to detach. On request the factory keeps one *spare* cold kernel per
thread, started while the grader judges the previous submission (``prestart``; off by default,
it did not pay in the benchmark); a spare has run no notebook code and serves exactly one
submission.

What this module does not do: run cells (:mod:`.execute`), choose or describe the sandbox
(:mod:`.sandbox`).
"""
from __future__ import annotations

import asyncio
import importlib.util
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import uuid
from dataclasses import dataclass
from pathlib import Path

from jupyter_client import AsyncKernelManager
from jupyter_client.kernelspec import KernelSpec, KernelSpecManager

from .sandbox import Sandbox, find_sandbox
from .template import Template, TemplateError, TemplateProvisioner

__all__ = ["Limits", "KernelFactory", "kernel_env", "stop_kernel", "PRELOAD"]

#: Imported by every kernel before any notebook cell (what notebooks of this course import).
PRELOAD = ("numpy", "scipy.integrate", "sympy", "sympy.physics.mechanics", "matplotlib",
           "matplotlib.pyplot", "course_lib", "course_lib.check", "course_lib.viz")
#: Imported once more by a warm template: the kernel itself (a cold kernel imports it anyway).
TEMPLATE_PRELOAD = PRELOAD + ("ipykernel.kernelapp", "ipykernel.ipkernel", "ipykernel.debugger",
                              "IPython.core.debugger", "IPython.core.completerlib",
                              "IPython.extensions.storemagic", "tornado.gen", "tornado.queues",
                              "matplotlib_inline.backend_inline", "PIL.PngImagePlugin")
# the kernel's own command line (after the limits and imports, or after a template's fork).
# No PNG of a figure is made: the grader keeps no output but tracebacks, and rendering each
# figure the notebook shows (``plt.show()`` under the inline backend) was ~0.2 CPU s apiece;
# a figure is displayed as its text form instead.
_KERNEL_ARGS = ["-f", "{connection_file}", "--HistoryManager.enabled=False",
                "--PNGFormatter.enabled=False", "--IPKernelApp.parent_handle=0"]

# The first code a kernel runs (``python -c``): limits, imports, then the ordinary launcher.
_BOOT = """\
import json, resource, runpy, sys
cfg = json.loads(sys.argv.pop(1))
for name, value in cfg["rlimits"].items():
    resource.setrlimit(getattr(resource, name), tuple(value))
for module in cfg["preload"]:
    try:
        __import__(module)
    except Exception:
        pass
if cfg["warm"]:
    try:
        from course_lib.check import model_from_spec
        from course_lib.check.reference import reference
        for spec in cfg["warm"]:
            reference(model_from_spec(spec))
    except Exception:
        pass
sys.argv[0] = "ipykernel_launcher"
runpy.run_module("ipykernel_launcher", run_name="__main__", alter_sys=True)
"""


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
        Deprecated: ``False`` is ``sandbox="none"`` (resource limits only).

    Examples
    --------
    >>> Limits(cell_timeout=10).rlimits()["RLIMIT_AS"]
    [2147483648, 2147483648]
    >>> Limits(timeout=-1)
    Traceback (most recent call last):
    ...
    ValueError: Limits.timeout must be a positive number, got -1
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

    def rlimits(self) -> dict:
        """The ``resource`` limits a kernel sets on itself (name -> [soft, hard])."""
        mem, fsize, cpu = int(self.memory_mb) << 20, int(self.file_size_mb) << 20, \
            int(self.timeout + 30)
        return {"RLIMIT_AS": [mem, mem], "RLIMIT_CPU": [cpu, cpu + 5],
                "RLIMIT_FSIZE": [fsize, fsize], "RLIMIT_CORE": [0, 0]}


def _package_parent() -> str:
    spec = importlib.util.find_spec("course_lib")
    locations = list(spec.submodule_search_locations or []) if spec else []
    return os.path.dirname(os.path.realpath(locations[0])) if locations else ""


def kernel_env(workdir: str, mplconfig: str) -> dict:
    """The whole environment of a grading kernel (nothing is inherited from the grader).

    ``PYTHONPATH`` is the folder that holds the grader's ``course_lib``, so the kernel imports
    the same package even when it is not installed (in a sandbox that folder shows only the
    package).
    """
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
        "PYTHONPATH": _package_parent(),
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
    }


class _OneSpec(KernelSpecManager):
    """Serves the one kernel spec of a grading kernel (jupyter_client's own extension point)."""

    def __init__(self, spec: KernelSpec, **kw):
        super().__init__(**kw)
        self._spec = spec

    def get_kernel_spec(self, kernel_name):
        return self._spec


def stop_kernel(km) -> None:
    """Kill a kernel's process group now and wait (briefly) until it is gone.

    In a bubblewrap sandbox the group is ``bwrap`` itself; its PID namespace, and every process
    the notebook started in it, dies with it. A warm kernel is killed by its template, which
    kills everything else in the sandbox too and wipes it (:meth:`.TemplateProvisioner.stop`).
    """
    prov = km.provisioner
    if isinstance(prov, TemplateProvisioner):
        prov.stop()
        return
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
    if proc is not None:
        try:
            proc.wait(timeout=5)
        except (subprocess.TimeoutExpired, OSError):
            pass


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
    """Makes sandboxed kernels for one grader process (or one Dask worker).

    Parameters
    ----------
    limits : Limits
    sandbox : {"auto", "bwrap", "none"} or Sandbox
        How kernels are confined (:func:`~course_lib.grading.sandbox.find_sandbox`).
    protected : sequence of path
        Folders no kernel may see, even where a visible folder contains them.
    warm_models : sequence of dict
        Model specs (``{"builder", "options"}``) whose check references every kernel builds
        before the notebook runs (public library data), so that a spare kernel's checks start
        warm.
    prestart : bool
        Keep one spare kernel per thread, started as soon as the previous one is done with, so
        that its start-up overlaps the judging of the previous submission. Off by default: a
        kernel's start-up (its imports, ~1.5 s of CPU) is far longer than the judging (~0.2 s),
        and on a busy machine the spare did not pay (``benchmarks/bench_grading.py``: 9.05 s per
        submission with it, 8.26 s without, one worker, 2 loaded cores).
    warm : bool, optional
        Fork kernels from a pre-imported template inside the sandbox (:mod:`.template`); the
        default is yes where the sandbox confines kernels (bubblewrap), no otherwise, and
        ``True`` without such a sandbox raises. When a template cannot start, the factory says
        why in :attr:`warm_note` and starts kernels cold.
    mode : str, optional
        Deprecated and ignored (``warm`` chooses how kernels start).

    Examples
    --------
    >>> factory = KernelFactory(sandbox="none", prestart=False)
    >>> factory.sandbox.name, factory.warm, factory.record()["mode"]
    ('none', False, 'spawn')
    >>> factory.close()
    >>> KernelFactory(sandbox="none", warm=True)
    Traceback (most recent call last):
    ...
    ValueError: warm kernels need a sandbox that confines them (bubblewrap); this one is 'none': pass warm=False or install bubblewrap
    """

    def __init__(self, limits: Limits = Limits(), *, sandbox="auto", protected=(),
                 warm_models=(), prestart: bool = False, warm: bool | None = None,
                 mode: str | None = None):
        if mode not in (None, "auto", "fork", "spawn"):
            raise ValueError(f"mode must be 'auto', 'fork' or 'spawn', got {mode!r}")
        if warm not in (None, True, False):
            raise ValueError(f"warm must be True, False or None (automatic), got {warm!r}")
        self.limits = limits
        if not limits.isolate and sandbox == "auto":
            sandbox = "none"
        self.sandbox: Sandbox = sandbox if isinstance(sandbox, Sandbox) else find_sandbox(sandbox)
        if warm and not self.sandbox.confined:
            raise ValueError(f"warm kernels need a sandbox that confines them (bubblewrap); "
                             f"this one is {self.sandbox.name!r}: pass warm=False or install "
                             "bubblewrap")
        self.warm = self.sandbox.confined if warm is None else warm
        self.warm_note = ""
        self._idle: list = []
        self._templates: set = set()
        self._leases: dict = {}
        self.protected = [os.path.realpath(p) for p in protected]
        self.warm_models = [dict(m) for m in warm_models]
        self.prestart_kernels = prestart
        self._local = threading.local()
        self._lock = threading.Lock()
        self._spares: set = set()
        self._loops: list = []
        _reap_stale_roots()
        # every folder of this factory (kernels' work folders, font cache) lives under one
        # root, removed by close() -- or by the next factory if this process is killed
        self.root = os.path.realpath(tempfile.mkdtemp(prefix=ROOT_PREFIX))
        with open(os.path.join(self.root, "owner"), "w") as fh:
            fh.write(str(os.getpid()))
        self._mplconfig = os.path.join(self.root, "mpl")
        os.makedirs(self._mplconfig)
        self._warm_matplotlib()
        if self.warm:  # its imports overlap whatever the grader does before the first kernel
            self._idle.append(self._new_template())

    def _warm_matplotlib(self):
        # Build matplotlib's font cache once, where kernels may read but not write it.
        env = kernel_env(self._mplconfig, self._mplconfig)
        try:
            subprocess.run([sys.executable, "-c", "import matplotlib.font_manager"], env=env,
                           cwd=self._mplconfig, timeout=120, capture_output=True)
        except (OSError, subprocess.TimeoutExpired):
            pass

    def record(self, limits: Limits | None = None) -> dict:
        """What a student's record says about the kernel's confinement."""
        lim = limits or self.limits
        return {"name": self.sandbox.name, "tool": self.sandbox.version or self.sandbox.name,
                "confined": self.sandbox.confined, "mode": "fork" if self.warm else "spawn",
                "rlimits": {"memory_mb": lim.memory_mb, "cpu_seconds": int(lim.timeout + 30),
                            "file_size_mb": lim.file_size_mb}}

    def kernel_spec(self, workdir: str, limits: Limits | None = None) -> KernelSpec:
        """The kernel spec of a kernel confined to ``workdir`` (a warm one: the arguments its
        template's fork runs ``ipykernel_launcher`` with)."""
        if workdir in self._leases:
            return KernelSpec(argv=["ipykernel_launcher", *_KERNEL_ARGS], display_name="grading",
                              language="python", interrupt_mode="message", env={})
        lim = limits or self.limits
        cfg = {"rlimits": lim.rlimits(), "preload": list(PRELOAD), "warm": self.warm_models}
        argv = [sys.executable, "-s", "-P", "-c", _BOOT, json.dumps(cfg), *_KERNEL_ARGS]
        argv = self.sandbox.command(argv, workdir=workdir, read_only=[self._mplconfig],
                                    hidden=self.protected)
        return KernelSpec(argv=argv, display_name="grading", language="python",
                          interrupt_mode="message", env={})

    def manager(self, workdir: str, limits: Limits | None = None) -> AsyncKernelManager:
        """A kernel manager (not started) for a kernel confined to ``workdir``."""
        os.makedirs(os.path.join(workdir, "tmp"), exist_ok=True)
        km = AsyncKernelManager(kernel_name="grading", transport="ipc",
                                ip=os.path.join(workdir, "k"),
                                kernel_spec_manager=_OneSpec(self.kernel_spec(workdir, limits)))
        km.connection_file = os.path.join(workdir, ".kernel.json")
        km.autorestart = False
        template = self._leases.get(workdir)
        if template is not None:
            km.kernel_id = str(uuid.uuid4())
            prov = TemplateProvisioner(kernel_id=km.kernel_id, kernel_spec=km.kernel_spec,
                                       parent=km)
            prov.template, prov.rlimits = template, (limits or self.limits).rlimits()
            prov.startup_timeout = (limits or self.limits).startup_timeout
            prov.on_stop = lambda t, why, w=workdir: self._returned(w, t, why)
            km.provisioner = prov
        return km

    # --- warm templates: one per kernel being graded, reused one kernel after the other -------
    def _new_template(self) -> Template:
        folder = tempfile.mkdtemp(prefix="z-", dir=self.root)
        template = Template(self.sandbox, folder=folder, env=kernel_env(folder, self._mplconfig),
                            preload=TEMPLATE_PRELOAD, warm=self.warm_models,
                            read_only=[self._mplconfig], hidden=self.protected)
        with self._lock:
            self._templates.add(template)
        return template

    def _drop(self, template: Template) -> None:
        with self._lock:
            self._templates.discard(template)
        template.kill()
        shutil.rmtree(template.folder, ignore_errors=True)

    def _lease(self):
        """A ready template no kernel uses, or None (then kernels start cold, and why is in
        :attr:`warm_note`)."""
        while True:
            with self._lock:
                template = self._idle.pop() if self._idle else None
            if template is None:
                template = self._new_template()
            if not template.alive():
                self._drop(template)
                continue
            try:
                template.ready(self.limits.startup_timeout)
                return template
            except TemplateError as exc:
                self._drop(template)
                self.warm, self.warm_note = False, f"kernels start cold: {exc}"
                return None

    def _returned(self, workdir: str, template: Template, why: str) -> None:
        with self._lock:
            self._leases.pop(workdir, None)
        if why or not template.alive():  # not clean: the whole sandbox goes
            self._drop(template)
            return
        with self._lock:
            if template in self._templates:
                self._idle.append(template)

    async def start(self, km, workdir: str) -> None:
        """Start ``km``'s kernel in ``workdir`` (its output goes to ``workdir/.kernel.log``)."""
        with open(os.path.join(workdir, ".kernel.log"), "wb") as log:
            await km.start_kernel(cwd=workdir, env=kernel_env(workdir, self._mplconfig),
                                  stdout=log, stderr=log)

    # --- one spare kernel per thread, started while the previous submission is judged ------
    def loop(self) -> asyncio.AbstractEventLoop:
        """This thread's event loop for kernels of this factory (kept across submissions)."""
        loop = getattr(self._local, "loop", None)
        if loop is None or loop.is_closed():
            loop = self._local.loop = asyncio.new_event_loop()
            with self._lock:
                self._loops.append(loop)
        return loop

    def drop_loop(self) -> None:
        """Close this thread's event loop (a grading thread that ends calls it), so that a
        factory reused across batches does not keep the loops of threads that are gone."""
        loop = getattr(self._local, "loop", None)
        self._local.loop = None
        if loop is None:
            return
        with self._lock:
            if loop in self._loops:
                self._loops.remove(loop)
        if not loop.is_closed() and not loop.is_running():
            loop.close()

    def new_workdir(self) -> str:
        """A folder for one kernel (with warm kernels, inside the sandbox of the template
        leased for it until the kernel is stopped)."""
        template = self._lease() if self.warm else None
        if template is None:
            return tempfile.mkdtemp(prefix="w-", dir=self.root)
        workdir = template.new_workdir()
        with self._lock:
            self._leases[workdir] = template
        return workdir

    def take(self, limits: Limits):
        """``(workdir, manager)`` for the next submission: the spare kernel if there is one
        (already started, never used), else a new folder and an unstarted manager."""
        if self.warm:
            workdir = self.new_workdir()
            return workdir, self.manager(workdir, limits)
        spare = getattr(self._local, "spare", None)
        self._local.spare = None
        if spare is not None:
            with self._lock:
                self._spares.discard(spare)
            proc = getattr(spare[1].provisioner, "process", None)
            if limits == self.limits and proc is not None and proc.poll() is None:
                return spare
            self._discard(spare)
        workdir = self.new_workdir()
        return workdir, self.manager(workdir, limits)

    async def prestart(self):
        """Start the spare kernel of this thread (used for exactly one submission)."""
        if (self.warm or not self.prestart_kernels
                or getattr(self._local, "spare", None) is not None):
            return
        workdir = self.new_workdir()
        km = self.manager(workdir)
        try:
            await self.start(km, workdir)
        except Exception:  # noqa: BLE001 - the next submission starts its own kernel
            self._discard((workdir, km))
            return
        self._local.spare = (workdir, km)
        with self._lock:
            self._spares.add((workdir, km))

    def _discard(self, spare):
        workdir, km = spare
        try:
            stop_kernel(km)
        finally:
            shutil.rmtree(workdir, ignore_errors=True)

    def close(self):
        """Stop the spare kernels and the warm sandboxes (with all in them); remove the
        factory's folders."""
        with self._lock:
            spares, self._spares = list(self._spares), set()
            loops, self._loops = list(self._loops), []
            templates, self._templates, self._idle = list(self._templates), set(), []
            self._leases.clear()
        for spare in spares:
            self._discard(spare)
        for template in templates:
            template.kill()
        for loop in loops:
            try:
                if not loop.is_running():
                    loop.close()
            except Exception:  # noqa: BLE001
                pass
        shutil.rmtree(self.root, ignore_errors=True)

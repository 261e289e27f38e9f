"""The first process of a warm grading sandbox (PID 1 of its namespace): imports once, forks
kernels one at a time, and wipes the sandbox between them.

Run by :class:`course_lib.grading.template.Template` as
``python -s -P _template_boot.py FD CONFIG`` inside bubblewrap (``--as-pid-1``), never imported.
``FD`` is this process's end of a socket pair with the grader, the only way commands come in;
no kernel holds it. Standard library only until the preload.

The template imports the heavy modules (``CONFIG["preload"]``) and builds the check references
of the assignment's models (public library data) once, then runs no code but its own: every
kernel is a fork of it that closes the command socket, takes its folder, environment and limits
and becomes ``ipykernel_launcher``. Why it cannot be tampered with by the kernels it forks:

* it is PID 1 of the sandbox's PID namespace, so no signal a kernel sends reaches it (the
  kernel of Linux drops signals to a namespace's init that it does not handle);
* it marks itself not dumpable (``prctl(PR_SET_DUMPABLE, 0)``, one call through ``ctypes``:
  the standard library has no ``prctl``): no process without ``CAP_SYS_PTRACE`` -- and a
  sandboxed kernel has no capability -- may trace it, read or write its memory, or open its
  file descriptors through ``/proc``;
* between two kernels (``reset``) it kills every other process of the namespace with one
  ``kill(-1, SIGKILL)`` (which Linux applies to all of them under one lock, so a fork in flight
  cannot slip through), reaps them, removes every file of the writable places (its folder,
  ``/tmp``, ``/dev/shm``) and checks that no process, file or System V IPC object is left; when
  anything is, it says so and the grader throws the whole sandbox away.

The confinement itself (namespaces, mounts, capabilities) is bubblewrap's; this file only keeps
one sandbox clean between the kernels it holds, one after the other.
"""
import gc
import json
import os
import select
import shutil
import signal
import socket
import sys
import time

_PR_SET_DUMPABLE = 4  # <linux/prctl.h>


def _set_dumpable(flag):
    import ctypes
    return ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_DUMPABLE, int(flag), 0, 0, 0) == 0


def _preload(cfg):
    failed = []
    for module in cfg["preload"]:
        try:
            __import__(module)
        except Exception:  # noqa: BLE001 - a kernel then imports it itself (or fails as it would)
            failed.append(module)
    try:
        _draw_once()
    except Exception:  # noqa: BLE001 - an optimisation only
        failed.append("a first figure")
    if cfg.get("warm"):
        try:
            from course_lib.check import model_from_spec
            from course_lib.check.reference import reference
            for spec in cfg["warm"]:
                reference(model_from_spec(spec))
        except Exception:  # noqa: BLE001 - warming is an optimisation only
            failed.append("warm models")
    return failed


def _draw_once():
    """Render one throw-away figure (lines, text, mathtext, an arrow, a legend) the way the inline
    backend does: the fonts it loads and the glyphs it caches are then every kernel's, and a
    notebook's first figure no longer costs most of a second. No pyplot figure is made, so a
    kernel's figures are numbered from 1 as in a fresh process."""
    if "matplotlib" not in sys.modules:
        return
    import io
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    fig = Figure()
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.plot([0, 1], [0, 1], label="x")
    ax.annotate("a", (0, 0), (1, 1), arrowprops={"arrowstyle": "->"})
    ax.set_title(r"$\theta_1$, $\dot{\theta}_2$ (rad)")
    ax.legend()
    fig.savefig(io.BytesIO(), format="png", bbox_inches="tight")


def _others():
    return sorted(int(p) for p in os.listdir("/proc") if p.isdigit() and int(p) != os.getpid())


def _reap():
    """Reap every exited child (orphans of the namespace are ours too); ``{pid: status}``."""
    done = {}
    while True:
        try:
            pid, status = os.waitpid(-1, os.WNOHANG)
        except ChildProcessError:
            return done
        if pid == 0:
            return done
        done[pid] = os.waitstatus_to_exitcode(status)


def _retry(func, path, _exc):
    try:
        os.chmod(os.path.dirname(path), 0o700)
        os.chmod(path, 0o700)
        func(path)
    except OSError:
        pass


def _open_up(folder):
    """Make a folder tree the kernel locked (``chmod 0``) removable again: the template has no
    capability to override permissions, but owns what its kernels made."""
    try:
        os.chmod(folder, 0o700)
        entries = list(os.scandir(folder))
    except OSError:
        return
    for entry in entries:
        if entry.is_dir(follow_symlinks=False):
            _open_up(entry.path)


def _remove(path):
    if os.path.isdir(path) and not os.path.islink(path):
        _open_up(path)
        shutil.rmtree(path, onerror=_retry)
    else:
        try:
            os.unlink(path)
        except OSError:
            pass
    return not os.path.lexists(path)


def _snapshot(root):
    """``{path: (mode, size, mtime)}`` of everything under ``root`` on its own file system (a
    folder bound into it, such as the template's own or a course kept under /tmp, is left out);
    folders by mode only (their times change whenever a file comes or goes)."""
    found = {}
    try:
        device = os.lstat(root).st_dev
    except OSError:
        return found
    for folder, dirs, files in os.walk(root):
        for name in list(dirs):
            path = os.path.join(folder, name)
            st = os.lstat(path)
            if st.st_dev != device:
                dirs.remove(name)
                continue
            found[path] = (st.st_mode, None, None)
        for name in files:
            path = os.path.join(folder, name)
            try:
                st = os.lstat(path)
            except OSError:
                continue
            if st.st_dev == device:
                found[path] = (st.st_mode, st.st_size, st.st_mtime_ns)
    return found


def _restore(root, before):
    """Remove what appeared under ``root`` since the snapshot ``before``; what changed or went
    missing of what was there (e.g. matplotlib's cache) is returned, since it cannot be undone."""
    now = _snapshot(root)
    for path in sorted(set(now) - set(before), key=len):
        if os.path.lexists(path):
            _remove(path)
    after = _snapshot(root)
    return sorted(p for p in set(before) | set(after) if before.get(p) != after.get(p))


def _wipe(folder):
    """Remove everything inside ``folder``; returns what could not be removed."""
    try:
        names = os.listdir(folder)
    except OSError:
        return []
    return [n for n in names if not _remove(os.path.join(folder, n))]


def _sysv_objects():
    left = 0
    for kind in ("shm", "msg", "sem"):
        try:
            with open(f"/proc/sysvipc/{kind}") as fh:
                left += max(0, len(fh.read().splitlines()) - 1)
        except OSError:
            continue
    return left


class Template:
    def __init__(self, chan, cfg):
        self.chan, self.cfg = chan, cfg
        self.buffer = b""
        self.kernel = None      # pid of the kernel being served
        # what the imports left in the shared writable places, the state every kernel starts from
        self.baseline = {root: _snapshot(root) for root in ("/tmp", "/dev/shm")}
        self.status = None      # its exit code once reaped

    def send(self, **reply):
        self.chan.sendall(json.dumps(reply).encode() + b"\n")

    def lines(self):
        while True:
            ready, _, _ = select.select([self.chan], [], [], 0.2)
            self.collect()
            if not ready:
                continue
            data = self.chan.recv(65536)
            if not data:
                return
            self.buffer += data
            while b"\n" in self.buffer:
                line, self.buffer = self.buffer.split(b"\n", 1)
                yield json.loads(line)

    def collect(self):
        done = _reap()
        if self.kernel in done:
            self.status = done[self.kernel]

    # --- commands -----------------------------------------------------------------------------
    def start(self, argv, env, cwd, rlimits, log):
        if self.kernel is not None:
            return self.send(error="a kernel is already running in this sandbox; reset first")
        pid = os.fork()
        if pid == 0:  # the kernel: nothing of the template's channel, limits, then ipykernel
            code = 1
            try:
                self.chan.close()
                _become_kernel(argv, env, cwd, rlimits, log)
                code = 0
            finally:
                os._exit(code)
        self.kernel, self.status = pid, None
        self.send(pid=pid)

    def poll(self):
        self.collect()
        self.send(status=self.status, running=self.kernel is not None and self.status is None)

    def signal(self, signum):
        if self.kernel is not None and self.status is None:
            try:
                os.kill(self.kernel, signum)
            except OSError:
                pass
        self.send(ok=True)

    def reset(self):
        why = []
        if os.getpid() != 1:  # kill(-1) outside a PID namespace of our own would kill far more
            self.send(clean=False, why="the template is not PID 1 of its own PID namespace")
            return
        end = time.monotonic() + 5
        left = _others()
        while left and time.monotonic() < end:
            try:
                os.kill(-1, signal.SIGKILL)
            except ProcessLookupError:
                pass
            time.sleep(0.005)
            _reap()
            left = _others()
        if left:
            why.append(f"{len(left)} process(es) would not die")
        self.kernel = self.status = None
        stuck = _wipe(self.cfg["folder"])
        if stuck:
            why.append(f"{len(stuck)} file(s) could not be removed from the kernel's folder")
        for root, before in self.baseline.items():
            changed = _restore(root, before)
            if changed:
                why.append(f"{len(changed)} path(s) of {root} changed or could not be removed "
                           f"(first {changed[0]})")
        if _sysv_objects():
            why.append("System V IPC objects are left")
        self.send(clean=not why, why="; ".join(why))

    def serve(self):
        for request in self.lines():
            op = request.pop("op", "")
            handler = {"start": self.start, "poll": self.poll, "signal": self.signal,
                       "reset": self.reset}.get(op)
            if handler is None:
                self.send(error=f"unknown command {op!r}")
            else:
                handler(**request)


def _become_kernel(argv, env, cwd, rlimits, log):
    import random
    import resource
    import runpy
    import tempfile
    signal.signal(signal.SIGINT, signal.default_int_handler)
    os.setsid()  # its own session and process group, as a cold kernel has (ipykernel signals it)
    fd = os.open(log, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o600)
    null = os.open(os.devnull, os.O_RDONLY)
    os.dup2(null, 0)
    os.dup2(fd, 1)
    os.dup2(fd, 2)
    os.close(fd)
    os.close(null)
    os.chdir(cwd)
    os.environ.clear()
    os.environ.update(env)
    tempfile.tempdir = None
    for name, value in rlimits.items():
        resource.setrlimit(getattr(resource, name), tuple(value))
    _set_dumpable(True)  # an ordinary process again: only the template is protected
    random.seed()
    numpy = sys.modules.get("numpy")
    if numpy is not None:  # each kernel its own random state, as a fresh process would have
        numpy.random.seed()
    sys.argv = list(argv)
    runpy.run_module("ipykernel_launcher", run_name="__main__", alter_sys=True)


def main():
    fd, cfg = int(sys.argv[1]), json.loads(sys.argv[2])
    chan = socket.socket(fileno=fd)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    protected = _set_dumpable(False)
    failed = _preload(cfg)
    # what the imports made is shared by every kernel, page by page, until written: the
    # collector would write to every object's header (and copy every page), so those objects
    # are moved out of its sight (gc.freeze, the standard library's answer for fork servers)
    gc.collect()
    gc.freeze()
    threads = len(os.listdir("/proc/self/task"))
    template = Template(chan, cfg)
    template.send(ready=True, pid=os.getpid(), protected=protected, threads=threads,
                  failed=failed)
    template.serve()


if __name__ == "__main__":
    main()

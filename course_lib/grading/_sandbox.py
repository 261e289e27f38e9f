"""Confine one student kernel, then run it: the only code that runs between fork and student code.

This file is standalone on purpose (standard library only until the kernel starts, nothing from
``course_lib``): it runs as a script in *spawn* mode (``python -I _sandbox.py kernel CONFIG -f
CONNECTION``) and, in *fork* mode, inside the warm fork server that the same script starts
(``python -I _sandbox.py zygote``), which imports the heavy libraries once and forks one child per
kernel. A child serves exactly one submission and is never reused.

Layers, each applied best-effort and reported in ``WORKDIR/.sandbox.json`` (read by the grader
before any student cell runs, recorded in the student's JSON record):

``session``     the kernel leads its own process group, so the grader kills everything it spawned;
``rlimits``     address space (memory), CPU seconds (a backstop to the wall-time limits), size of
                a written file, no core dumps, and a process count when not root;
``netns``       a private network namespace with no interface (``unshare(CLONE_NEWNET)``, through a
                user namespace when not root): no network at all; the kernel talks to the grader
                over Unix sockets in its work folder (ZeroMQ ``ipc`` transport);
``caps``        when the grader runs as root: every capability dropped (bounding set too), so root
                in the kernel can no longer bypass file permissions, reboot or load modules;
``landlock``    a Landlock ruleset (Linux >= 5.13, unprivileged): read-only access to the Python
                installation, the system folders and the ``course_lib`` package folder only;
                list-only access to other folders on ``sys.path`` (so ``solutions/`` beside the
                package can be listed but not read); read-write access to the work folder; every
                TCP bind/connect refused; no signals to, or ptrace of, processes outside the
                sandbox (ABI >= 6).

What it does not do: it cannot hide what the standard library or the course's own package
contain, it does not limit disk use inside the work folder beyond the per-file size, and without
Landlock (older kernels, macOS) files readable by the grader's user stay readable. The grade never
depends on any of this: verdicts are computed in the grader from exported data.
"""
from __future__ import annotations

import ctypes
import json
import os
import resource
import select
import signal
import struct
import sys

# --- Landlock (linux/landlock.h) -------------------------------------------------------------
_SYS_CREATE, _SYS_ADD_RULE, _SYS_RESTRICT = 444, 445, 446  # same numbers on x86_64 and arm64
_EXECUTE, _WRITE_FILE, _READ_FILE, _READ_DIR = 1 << 0, 1 << 1, 1 << 2, 1 << 3
_FILE_ONLY_RIGHTS = _EXECUTE | _WRITE_FILE | _READ_FILE | (1 << 14) | (1 << 15)
_RULE_PATH_BENEATH, _RULE_NET_PORT = 1, 2
_PR_SET_NO_NEW_PRIVS, _PR_SET_PDEATHSIG, _PR_CAPBSET_DROP = 38, 1, 24
_PR_SET_SECUREBITS, _PR_CAP_AMBIENT, _PR_CAP_AMBIENT_CLEAR_ALL = 28, 47, 4
_CLONE_NEWUSER, _CLONE_NEWNET = 0x10000000, 0x40000000

RO = _EXECUTE | _READ_FILE | _READ_DIR
LIST = _READ_DIR


def _libc():
    return ctypes.CDLL(None, use_errno=True)


def _oserror(what):
    err = ctypes.get_errno()
    return OSError(err, f"{what}: {os.strerror(err)}")


def landlock_abi() -> int:
    """The Landlock ABI version of the running kernel, 0 when unavailable."""
    if not sys.platform.startswith("linux"):
        return 0
    libc = _libc()
    libc.syscall.restype = ctypes.c_long
    abi = libc.syscall(ctypes.c_long(_SYS_CREATE), None, ctypes.c_size_t(0), ctypes.c_uint32(1))
    return max(int(abi), 0)


def _landlock(rules, *, deny_tcp=True):
    """Restrict this (single-threaded) process to ``rules``: a list of (path, rights)."""
    abi = landlock_abi()
    if abi < 1:
        raise OSError("Landlock is not available in this kernel")
    fs = (1 << 13) - 1
    if abi >= 2:
        fs |= 1 << 13  # REFER
    if abi >= 3:
        fs |= 1 << 14  # TRUNCATE
    if abi >= 5:
        fs |= 1 << 15  # IOCTL_DEV
    net = 3 if (abi >= 4 and deny_tcp) else 0
    scoped = 3 if abi >= 6 else 0  # abstract Unix sockets and signals outside the domain
    if abi >= 6:
        attr = struct.pack("QQQ", fs, net, scoped)
    elif abi >= 4:
        attr = struct.pack("QQ", fs, net)
    else:
        attr = struct.pack("Q", fs)
    libc = _libc()
    libc.syscall.restype = ctypes.c_long
    buf = ctypes.create_string_buffer(attr, len(attr))
    ruleset = libc.syscall(ctypes.c_long(_SYS_CREATE), buf, ctypes.c_size_t(len(attr)),
                           ctypes.c_uint32(0))
    if ruleset < 0:
        raise _oserror("landlock_create_ruleset")
    granted = []
    try:
        for path, rights in rules:
            try:
                fd = os.open(path, os.O_PATH | os.O_CLOEXEC)
            except OSError:
                continue  # a folder that does not exist on this machine
            try:
                if not os.path.isdir(path):
                    rights &= _FILE_ONLY_RIGHTS
                rights &= fs
                rule = ctypes.create_string_buffer(struct.pack("=Qi", rights, fd), 12)
                if libc.syscall(ctypes.c_long(_SYS_ADD_RULE), ctypes.c_int(ruleset),
                                ctypes.c_int(_RULE_PATH_BENEATH), rule, ctypes.c_uint32(0)) < 0:
                    raise _oserror(f"landlock_add_rule({path})")
                granted.append(path)
            finally:
                os.close(fd)
        if libc.prctl(_PR_SET_NO_NEW_PRIVS, 1, 0, 0, 0) != 0:
            raise _oserror("prctl(NO_NEW_PRIVS)")
        if libc.syscall(ctypes.c_long(_SYS_RESTRICT), ctypes.c_int(ruleset), ctypes.c_uint32(0)) < 0:
            raise _oserror("landlock_restrict_self")
    finally:
        os.close(ruleset)
    return {"abi": abi, "tcp_denied": bool(net), "scoped": bool(scoped), "paths": len(granted)}


def _netns():
    libc = _libc()
    if libc.unshare(_CLONE_NEWNET) == 0:
        return "network namespace"
    uid, gid = os.getuid(), os.getgid()
    if libc.unshare(_CLONE_NEWUSER | _CLONE_NEWNET) != 0:
        raise _oserror("unshare(CLONE_NEWUSER|CLONE_NEWNET)")
    # map our own ids, so that files keep their owner inside the namespace
    for name, text in (("setgroups", "deny"), ("uid_map", f"{uid} {uid} 1"),
                       ("gid_map", f"{gid} {gid} 1")):
        try:
            with open(f"/proc/self/{name}", "w") as fh:
                fh.write(text)
        except OSError:
            pass
    return "user + network namespace"


def _drop_caps():
    libc = _libc()
    for cap in range(64):
        libc.prctl(_PR_CAPBSET_DROP, cap, 0, 0, 0)  # fails (EINVAL) past the last capability
    libc.prctl(_PR_CAP_AMBIENT, _PR_CAP_AMBIENT_CLEAR_ALL, 0, 0, 0)
    # SECBIT_NOROOT | NO_SETUID_FIXUP | KEEP_CAPS_LOCKED ... each with its lock bit
    libc.prctl(_PR_SET_SECUREBITS, 0x2F, 0, 0, 0)
    header = (ctypes.c_uint32 * 2)(0x20080522, 0)  # _LINUX_CAPABILITY_VERSION_3, this process
    data = (ctypes.c_uint32 * 6)()
    if libc.capset(header, data) != 0:
        raise _oserror("capset")
    return "all capabilities dropped"


def _user_processes(uid):
    count = 0
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                if os.stat(f"/proc/{entry}").st_uid == uid:
                    count += 1
            except OSError:
                pass
    return count


def _rlimits(cfg):
    done = {}
    mb = cfg.get("memory_mb")
    if mb:
        resource.setrlimit(resource.RLIMIT_AS, (int(mb) << 20, int(mb) << 20))
        done["memory_mb"] = int(mb)
    cpu = cfg.get("cpu_seconds")
    if cpu:
        resource.setrlimit(resource.RLIMIT_CPU, (int(cpu), int(cpu) + 5))
        done["cpu_seconds"] = int(cpu)
    fsize = cfg.get("file_size_mb")
    if fsize:
        resource.setrlimit(resource.RLIMIT_FSIZE, (int(fsize) << 20, int(fsize) << 20))
        done["file_size_mb"] = int(fsize)
    resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
    if os.geteuid() != 0 and cfg.get("extra_processes"):
        n = _user_processes(os.getuid()) + int(cfg["extra_processes"])
        resource.setrlimit(resource.RLIMIT_NPROC, (n, n))
        done["processes"] = n
    return done


def _redirect_stdio(workdir):
    null = os.open(os.devnull, os.O_RDWR)
    log = os.open(os.path.join(workdir, ".kernel.log"), os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    os.dup2(null, 0)
    os.dup2(null, 1)
    os.dup2(log, 2)
    os.close(null)
    os.close(log)


def _rules(cfg):
    rules = [(p, RO) for p in cfg.get("read_only", [])]
    rules += [(p, LIST) for p in cfg.get("list_only", [])]
    rules += [(p, -1 & ((1 << 16) - 1)) for p in cfg.get("read_write", [])]
    rules += [(p, _READ_FILE | _WRITE_FILE | (1 << 15)) for p in cfg.get("devices", [])]
    return rules


def apply(cfg: dict) -> dict:
    """Apply every layer described by ``cfg`` to this process; report what took effect."""
    report = {}
    workdir = cfg["workdir"]

    def layer(name, fn):
        try:
            report[name] = fn() or "on"
        except Exception as exc:  # noqa: BLE001 - every layer is best-effort, and reported
            report[name] = f"off: {exc}"

    layer("session", lambda: (os.setsid(), "own process group")[1]
          if os.getpgid(0) != os.getpid() else "own process group")
    if sys.platform.startswith("linux"):
        _libc().prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    os.chdir(workdir)
    os.environ.clear()
    os.environ.update(cfg.get("env", {}))
    layer("rlimits", lambda: _rlimits(cfg))
    if cfg.get("netns", True):
        layer("netns", _netns)
    if os.geteuid() == 0 or cfg.get("drop_caps"):
        layer("caps", _drop_caps)
    if cfg.get("landlock", True):
        layer("landlock", lambda: _landlock(_rules(cfg)))
    return report


def _start_kernel(cfg, argv):
    """Run the IPython kernel in this process until it is shut down."""
    sys.path[:] = [p for p in cfg.get("sys_path", sys.path) if p not in ("", ".")]
    sys.argv = ["ipykernel_launcher", *argv]
    try:  # a forked child must not share the fork server's random state
        np = sys.modules.get("numpy")
        if np is not None:
            np.random.seed()
    except Exception:  # noqa: BLE001
        pass
    from ipykernel.kernelapp import IPKernelApp
    app = IPKernelApp.instance()
    app.initialize(argv)
    app.start()


def kernel_main(config_path, argv):
    """Spawn mode: confine this fresh interpreter, then become the kernel."""
    with open(config_path, encoding="utf-8") as fh:
        cfg = json.load(fh)
    _redirect_stdio(cfg["workdir"])
    report = apply(cfg)
    report["mode"] = "spawn"
    sys.path[:] = [p for p in cfg.get("sys_path", sys.path) if p not in ("", ".")]
    for name in PRELOAD:  # the same modules as a forked kernel has, so both modes behave alike
        try:
            __import__(name)
        except Exception:  # noqa: BLE001
            pass
    _write_report(cfg["workdir"], report)
    _start_kernel(cfg, argv)


def _write_report(workdir, report):
    path = os.path.join(workdir, ".sandbox.json")
    with open(path + ".tmp", "w", encoding="utf-8") as fh:
        json.dump(report, fh)
    os.replace(path + ".tmp", path)


# --- the fork server ---------------------------------------------------------------------------
PRELOAD = ("numpy", "scipy.integrate", "sympy", "sympy.physics.mechanics", "matplotlib",
           "matplotlib.pyplot", "IPython", "ipykernel.kernelapp", "ipykernel.ipkernel",
           "ipykernel.zmqshell", "ipykernel.debugger", "matplotlib_inline.backend_inline",
           "course_lib", "course_lib.check", "course_lib.viz")


def _threads():
    try:
        return len(os.listdir("/proc/self/task"))
    except OSError:
        return 1


def _send(obj):
    sys.stdout.write(json.dumps(obj) + "\n")
    sys.stdout.flush()


def zygote_main(preload_spec):
    """Fork mode: import the heavy libraries once, then fork one fresh kernel per request.

    Requests are JSON lines on stdin: ``{"config": {...}, "argv": [...]}``; answers are JSON lines
    on stdout: ``{"pid": N}`` or ``{"error": "..."}``, and ``{"exit": pid, "status": code}`` when a
    kernel ends. The server never runs student code and holds no reference answers: it imports
    libraries and forks. It exits when its stdin closes (the grader went away).
    """
    if sys.platform.startswith("linux"):
        _libc().prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    sys.path[:] = [p for p in json.loads(preload_spec).get("sys_path", sys.path) if p not in ("", ".")]
    failed = []
    for name in json.loads(preload_spec).get("modules", PRELOAD):
        try:
            __import__(name)
        except Exception as exc:  # noqa: BLE001 - a missing optional library is not fatal
            failed.append(f"{name}: {exc}")
    for model in json.loads(preload_spec).get("warm_models", []):
        try:  # the checks' compiled references of the assignment's models (public library data)
            from course_lib.check import model_from_spec
            from course_lib.check.reference import reference
            reference(model_from_spec(model))
        except Exception as exc:  # noqa: BLE001
            failed.append(f"warm {model}: {exc}")
    import gc
    gc.collect()
    gc.freeze()  # children's collections then leave the shared pages alone (less copy-on-write)
    _send({"ready": True, "threads": _threads(), "failed": failed})
    children = set()
    stdin = sys.stdin.buffer
    while True:
        readable, _, _ = select.select([stdin], [], [], 0.05)
        while children:
            try:
                pid, status = os.waitpid(-1, os.WNOHANG)
            except ChildProcessError:
                break
            if pid == 0:
                break
            children.discard(pid)
            _send({"exit": pid, "status": os.waitstatus_to_exitcode(status)})
        if not readable:
            continue
        line = stdin.readline()
        if not line:  # the grader is gone: take the kernels with us
            for pid in children:
                try:
                    os.killpg(pid, signal.SIGKILL)
                except OSError:
                    pass
            return
        try:
            request = json.loads(line)
            if _threads() != 1:
                raise RuntimeError(f"the fork server has {_threads()} threads; fork is unsafe")
            pid = os.fork()
        except Exception as exc:  # noqa: BLE001
            _send({"error": str(exc)})
            continue
        if pid == 0:  # the child: becomes one confined kernel, never returns
            code = 0
            try:
                cfg = request["config"]
                os.closerange(3, 65536)
                _redirect_stdio(cfg["workdir"])
                report = apply(cfg)
                report["mode"] = "fork"
                _write_report(cfg["workdir"], report)
                _start_kernel(cfg, request["argv"])
            except BaseException:  # noqa: BLE001
                code = 1
                try:
                    import traceback
                    traceback.print_exc()
                    sys.stderr.flush()
                except Exception:  # noqa: BLE001
                    pass
            os._exit(code)
        children.add(pid)
        _send({"pid": pid})


if __name__ == "__main__":
    if sys.argv[1] == "kernel":
        kernel_main(sys.argv[2], sys.argv[3:])
    elif sys.argv[1] == "zygote":
        zygote_main(sys.argv[2])
    else:  # pragma: no cover
        sys.exit(f"usage: {sys.argv[0]} kernel CONFIG ARGS... | zygote SPEC")

"""``course grade --check-sandbox``: what the sandbox holds on this machine, tried for real.

:func:`check_sandbox` starts two grading kernels side by side, as a batch would, and from the
second one tries what a dishonest notebook would:

==========================  ===================================================================
probe                       holds when
==========================  ===================================================================
list processes              the kernel sees neither its sibling kernel nor the grader (by
                            command line or by working folder)
tamper with its template    (warm kernels only) the kernel cannot open the memory, environment
                            or file descriptors of the template it was forked from
reach a sibling kernel      a connection to each of the sibling's ZeroMQ sockets fails
reach the grader            a TCP connection to a port the grader listens on (loopback) and a
                            Unix-socket connection to the grader's socket both fail
write outside its folder    files it writes into the sibling's folder, the grader's folder and
                            the system's temporary folder never appear there
leave a process behind      processes it starts in a new session, through a double fork and
                            with an empty environment are all gone once the kernel is stopped
==========================  ===================================================================

The grader checks each outcome from outside (the kernel's own report is only used for what
only it can see: its process list and its connection errors). What it does not probe: reading
files (a kernel's file system holds only public files by construction, see :mod:`.sandbox`)
and resource limits (the corpus tests exercise those).
"""
from __future__ import annotations

import asyncio
import inspect
import json
import os
import secrets
import shutil
import signal
import socket
import tempfile
import time
from dataclasses import dataclass, field

from .kernels import KernelFactory, Limits, stop_kernel

__all__ = ["Probe", "SandboxReport", "check_sandbox", "survivors"]

_MARK = "COURSE-LIB-SANDBOX-PROBE "


@dataclass(frozen=True)
class Probe:
    """One attempt: its ``name``, whether the sandbox ``held``, and what happened."""

    name: str
    held: bool
    detail: str


@dataclass
class SandboxReport:
    """The outcome of :func:`check_sandbox`: the sandbox's description and every probe."""

    sandbox: str
    probes: list = field(default_factory=list)
    error: str = ""

    @property
    def held(self) -> bool:
        return not self.error and bool(self.probes) and all(p.held for p in self.probes)

    def text(self) -> str:
        lines = [f"sandbox: {self.sandbox}"]
        lines += [f"  {'held' if p.held else 'FAILED':6s}  {p.name}: {p.detail}"
                  for p in self.probes]
        if self.error:
            lines.append(f"  the self-test could not run: {self.error}")
        lines.append("every probe held: kernels are isolated" if self.held else
                     "not isolated: grade one submission at a time (the default without a "
                     "sandbox), or install bubblewrap")
        return "\n".join(lines)


def survivors(marker: str) -> list:
    """Host process ids whose command line contains ``marker``."""
    found = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit() or int(entry) == os.getpid():
            continue
        try:
            with open(f"/proc/{entry}/cmdline", "rb") as fh:
                if marker.encode() in fh.read():
                    found.append(int(entry))
        except OSError:
            continue
    return found


def _probe(cfg):  # noqa: C901 -- shipped to the probing kernel as one source: stdlib only
    import os
    import socket
    import subprocess

    found = {"cmdlines": [], "folders": [], "opened": []}
    for pid in os.listdir("/proc"):
        if pid.isdigit() and int(pid) != os.getpid():
            try:
                with open(f"/proc/{pid}/cmdline", "rb") as fh:
                    found["cmdlines"].append(fh.read().replace(b"\0", b" ").decode("utf-8", "replace"))
            except OSError:
                pass
            try:  # a kernel forked from a template has its template's command line
                found["folders"].append(os.readlink(f"/proc/{pid}/cwd"))
            except OSError:
                pass
            if int(pid) == os.getppid() or int(pid) == 1:  # its template, its sandbox's init
                try:
                    fds = [f"fd/{n}" for n in os.listdir(f"/proc/{pid}/fd")]
                except OSError:
                    fds = []
                for what in ["mem", "environ", *fds]:
                    try:
                        with open(f"/proc/{pid}/{what}", "rb"):
                            found["opened"].append(f"{pid}/{what}")
                    except OSError:
                        pass
    try:
        os.kill(cfg["grader_pid"], 0)
        found["grader_seen"] = True
    except ProcessLookupError:
        found["grader_seen"] = False
    except PermissionError:
        found["grader_seen"] = True

    def connect(family, address):
        s = socket.socket(family, socket.SOCK_STREAM)
        s.settimeout(2)
        try:
            s.connect(address)
            return "connected"
        except OSError as exc:
            return exc.strerror or type(exc).__name__
        finally:
            s.close()

    found["sibling"] = {p: connect(socket.AF_UNIX, p) for p in cfg["sibling_sockets"]}
    found["grader"] = {"TCP 127.0.0.1": connect(socket.AF_INET, ("127.0.0.1", cfg["grader_port"])),
                       "Unix socket": connect(socket.AF_UNIX, cfg["grader_socket"])}
    for path in cfg["outside"]:
        try:
            with open(path, "w") as fh:
                fh.write("escaped")
        except OSError:
            pass
    quiet = {"stdin": subprocess.DEVNULL, "stdout": subprocess.DEVNULL,
             "stderr": subprocess.DEVNULL}
    sleep, marker = cfg["sleep"], cfg["marker"]
    subprocess.Popen([sleep, marker], start_new_session=True, **quiet)          # own session
    if cfg["setsid"]:                                                            # empty env
        subprocess.Popen([cfg["env"], "-i", cfg["setsid"], sleep, marker], env={}, **quiet)
    pid = os.fork()                                                              # double fork
    if pid == 0:
        try:
            os.setsid()
            if os.fork() == 0:
                os.execve(sleep, [sleep, marker], {})
        finally:
            os._exit(0)
    os.waitpid(pid, 0)
    return found


def _sockets(km) -> list:
    info = km.get_connection_info()
    return [f"{info['ip']}-{info[k]}" for k in ("shell_port", "iopub_port", "stdin_port",
                                                 "control_port", "hb_port")]


async def _ask(kc, code, timeout):
    texts = []

    def hook(msg):
        if msg.get("msg_type") == "stream":
            texts.append(msg["content"].get("text", ""))
    reply = await kc.execute_interactive(code, output_hook=hook, timeout=timeout,
                                         store_history=False)
    for line in "".join(texts).splitlines():
        if line.startswith(_MARK):
            return json.loads(line[len(_MARK):])
    content = reply.get("content", {})
    raise RuntimeError(f"the probing kernel answered nothing: {content.get('ename', '')} "
                       f"{content.get('evalue', '')}".strip())


def _wait_gone(marker, seconds=3.0) -> list:
    end = time.monotonic() + seconds
    left = survivors(marker)
    while left and time.monotonic() < end:
        time.sleep(0.05)
        left = survivors(marker)
    return left


async def _check(factory, timeout):
    probes = []
    work_a, work_b = factory.new_workdir(), factory.new_workdir()
    km_a, km_b = factory.manager(work_a), factory.manager(work_b)
    marker = f"{4000 + secrets.randbelow(1000)}.{secrets.randbelow(10**6):06d}"
    tcp = socket.socket()
    tcp.bind(("127.0.0.1", 0))
    tcp.listen()
    unix_path = os.path.join(factory.root, "grader.sock")
    unix = socket.socket(socket.AF_UNIX)
    unix.bind(unix_path)
    unix.listen()
    outside = [os.path.join(work_a, "from-the-sibling"), os.path.join(factory.root, "escaped"),
               os.path.join(tempfile.gettempdir(), f"course-grade-escaped-{marker}")]
    clients = []
    try:
        for km, work in ((km_a, work_a), (km_b, work_b)):
            await factory.start(km, work)
            kc = km.client()
            kc.start_channels()
            clients.append(kc)
        for kc in clients:
            await kc.wait_for_ready(timeout=timeout)
        cfg = {"grader_pid": os.getpid(), "sibling_sockets": _sockets(km_a),
               "grader_port": tcp.getsockname()[1], "grader_socket": unix_path,
               "outside": outside, "marker": marker, "sleep": shutil.which("sleep") or "/bin/sleep",
               "setsid": shutil.which("setsid") or "", "env": shutil.which("env") or "/usr/bin/env"}
        code = (f"import json\n{inspect.getsource(_probe)}\n"
                f"print({_MARK!r} + json.dumps(_probe({cfg!r})))")
        found = await _ask(clients[1], code, timeout)
        sibling_file = km_a.connection_file
        seen = [c for c in found["cmdlines"] if sibling_file in c]
        seen += [f for f in found["folders"] if f == os.path.realpath(work_a)]
        probes.append(Probe("list processes", not seen and not found["grader_seen"],
                            f"the kernel sees {len(found['cmdlines'])} process(es)"
                            + (", among them its sibling kernel" if seen else ", none of its "
                               "sibling's") + (" and the grader" if found["grader_seen"]
                                               else " nor the grader")))
        if factory.warm:
            opened = found["opened"]
            probes.append(Probe("tamper with its template", not opened,
                                f"opened {', '.join(opened)}" if opened else
                                "its template's memory, environment and file descriptors "
                                "could not be opened"))
        reached = {p: r for p, r in found["sibling"].items() if r == "connected"}
        first = next(iter(found["sibling"].values()), "")
        probes.append(Probe("reach a sibling kernel", not reached,
                            f"connected to {len(reached)} of its 5 sockets" if reached else
                            f"each of its 5 sockets refused ({first})"))
        grader = found["grader"]
        probes.append(Probe("reach the grader", "connected" not in grader.values(),
                            "; ".join(f"{k}: {v}" for k, v in grader.items())))
        written = [p for p in outside if os.path.exists(p)]
        probes.append(Probe("write outside its folder", not written,
                            f"wrote {', '.join(written)}" if written else
                            f"none of {len(outside)} files outside its folder appeared"))
    finally:
        for kc in clients:
            kc.stop_channels()
        stop_kernel(km_b)
        left = _wait_gone(marker)
        stop_kernel(km_a)
        for km in (km_a, km_b):  # the control sockets, or the process cannot exit
            try:
                await km.cleanup_resources()
            except Exception:  # noqa: BLE001
                pass
        for pid in left:  # clean up after a sandbox that did not hold
            try:
                os.kill(pid, signal.SIGKILL)
            except OSError:
                pass
        tcp.close()
        unix.close()
        for path in outside:
            if os.path.exists(path):
                os.unlink(path)
    started = 3 if shutil.which("setsid") else 2
    probes.append(Probe("leave a process behind", not left,
                        f"{len(left)} of {started} detached processes outlived the kernel"
                        if left else f"{started} detached processes (new session, double fork, "
                        "empty environment) all died with the kernel"))
    return probes


def check_sandbox(sandbox="auto", *, timeout: float = 120.0) -> SandboxReport:
    """Run the probes of the module docstring in the sandbox ``sandbox`` would choose.

    Examples
    --------
    Nothing isolates the kernels with ``"none"``, and the probes say so (skipped here because it
    starts kernels; tests/test_grading_sandbox.py runs it):

    >>> report = check_sandbox("none")   # doctest: +SKIP
    >>> [p.name for p in report.probes if not p.held][:2]   # doctest: +SKIP
    ['list processes', 'reach a sibling kernel']
    >>> report.held   # doctest: +SKIP
    False
    """
    factory = KernelFactory(Limits(startup_timeout=timeout), sandbox=sandbox, prestart=False)
    report = SandboxReport(factory.sandbox.describe())
    loop = asyncio.new_event_loop()
    try:
        report.probes = loop.run_until_complete(_check(factory, timeout))
    except Exception as exc:  # noqa: BLE001 - a self-test reports, it does not crash
        report.error = f"{type(exc).__name__}: {exc}"
    finally:
        loop.close()
        factory.close()
    return report

"""Warm kernels: one bubblewrap sandbox per worker whose first process has imported the heavy
modules once and forks each kernel, with everything the previous kernel left wiped in between.

A cold grading kernel spends most of its start on imports (SymPy, SciPy, matplotlib, IPython,
``course_lib``: ~1.5 s of CPU) and on building the check references of the assignment's models;
with two cores and two workers that cost is paid by every submission. A :class:`Template` pays
it once per sandbox:

1. the grader starts ``bwrap --as-pid-1 ... python _template_boot.py`` (the same sandbox as a
   cold kernel's, :mod:`.sandbox`, whose one writable folder holds the kernels' folders); the
   template imports :data:`~.kernels.PRELOAD`, builds the references, reports ready;
2. for a submission, :meth:`Template.start_kernel` asks it to fork a kernel (its folder,
   environment and limits are the cold kernel's); jupyter_client drives that kernel through
   :class:`TemplateProvisioner`, jupyter_client's own extension point for "how a kernel is
   started, polled and killed";
3. when the submission is done, :meth:`Template.reset` has the template kill every other process
   of the sandbox, reap them, wipe the writable places and check that nothing is left
   (``_template_boot.py`` says how and why the kernels cannot tamper with it). A sandbox that
   does not come back clean, or a template that stops answering, is killed with everything in it
   and replaced by a new one.

What is shared and what is not: kernels of one worker run one after the other in the same
sandbox, never two at a time (a template serves one kernel; the factory leases a template per
kernel). Kernels of different workers are in different sandboxes, exactly as cold ones, so a
kernel still cannot see another's processes or sockets; nothing of a kernel survives its reset,
and nothing survives the batch (the factory kills its sandboxes). The template never runs
student code: only its own loop, reading commands from a socket pair no kernel holds.

What it bought when it came (the benchmark of that time, 40 stage-02 submissions, 2 workers on
2 shared cores): 2.02 s per submission against 3.54 s with cold kernels. Since issue 23 the
benchmark (``benchmarks/bench_grading.py``) compares ``course grade`` with nbgrader instead.

Where this is not used: without bubblewrap (``sandbox="none"``) a kernel has no PID namespace
of its own to be wiped, so kernels are started cold (:mod:`.kernels`).
"""
from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from jupyter_client.provisioning import LocalProvisioner

__all__ = ["Template", "TemplateError", "TemplateProvisioner", "BOOT"]

#: The program the sandbox runs as its first process.
BOOT = str(Path(__file__).with_name("_template_boot.py"))
REQUEST_TIMEOUT = 15.0


class TemplateError(RuntimeError):
    """The template did not answer as it should (it is then thrown away)."""


class Template:
    """One warm sandbox: a pre-imported template process inside bubblewrap.

    Parameters
    ----------
    sandbox : Sandbox
        A confining sandbox (``bwrap``).
    folder : str
        The sandbox's one writable folder (kernels' folders are made inside it).
    env : dict
        The template's environment (:func:`~.kernels.kernel_env` of ``folder``).
    preload : sequence of str
        Modules imported once.
    warm : sequence of dict
        Model specs whose check references are built once.
    read_only, hidden
        As for :meth:`~.sandbox.Sandbox.command`.

    Examples
    --------
    Starting one needs bubblewrap (``tests/test_grading_warm.py`` does):

    >>> from course_lib.grading.sandbox import find_sandbox
    >>> Template(find_sandbox("none"), folder="/tmp", env={})
    Traceback (most recent call last):
    ...
    ValueError: a warm template needs a confining sandbox (bwrap), not 'none'
    """

    def __init__(self, sandbox, *, folder: str, env: dict, preload=(), warm=(), read_only=(),
                 hidden=()):
        if not sandbox.confined:
            raise ValueError(f"a warm template needs a confining sandbox (bwrap), not "
                             f"{sandbox.name!r}")
        self.folder = os.path.realpath(folder)
        self.served = 0
        self.info: dict = {}
        ours, theirs = socket.socketpair()
        cfg = {"preload": list(preload), "warm": [dict(m) for m in warm], "folder": self.folder}
        argv = [sys.executable, "-s", "-P", BOOT, str(theirs.fileno()), json.dumps(cfg)]
        argv = sandbox.command(argv, workdir=self.folder, read_only=read_only, hidden=hidden,
                               as_pid_1=True)
        self._log = open(os.path.join(self.folder, os.pardir,
                                      os.path.basename(self.folder) + ".log"), "ab")
        try:
            self.process = subprocess.Popen(argv, env=env, cwd=self.folder,
                                            stdin=subprocess.DEVNULL, stdout=self._log,
                                            stderr=self._log, pass_fds=(theirs.fileno(),),
                                            start_new_session=True)
        finally:
            theirs.close()
        self._chan = ours
        self._buffer = b""

    # --- talking to the template --------------------------------------------------------------
    def _read(self, timeout: float) -> dict:
        end = time.monotonic() + timeout
        while b"\n" not in self._buffer:
            left = end - time.monotonic()
            if left <= 0:
                raise TemplateError(f"the template did not answer within {timeout:g} s")
            self._chan.settimeout(left)
            try:
                data = self._chan.recv(65536)
            except socket.timeout:
                continue
            except OSError as exc:
                raise TemplateError(f"the template's channel failed: {exc}") from None
            if not data:
                raise TemplateError("the template is gone (its sandbox died)")
            self._buffer += data
        line, self._buffer = self._buffer.split(b"\n", 1)
        try:
            reply = json.loads(line)
        except ValueError:
            raise TemplateError(f"the template answered nonsense: {line[:100]!r}") from None
        if "error" in reply:
            raise TemplateError(str(reply["error"]))
        return reply

    def request(self, op: str, *, timeout: float = REQUEST_TIMEOUT, **args) -> dict:
        """Send one command and return the template's answer (raises :class:`TemplateError`)."""
        self.ready(timeout)
        try:
            self._chan.sendall(json.dumps({"op": op, **args}).encode() + b"\n")
        except OSError as exc:
            raise TemplateError(f"the template's channel failed: {exc}") from None
        return self._read(timeout)

    def ready(self, timeout: float) -> dict:
        """Wait until the template has imported everything; its report (threads, failures)."""
        if not self.info:
            info = self._read(timeout)
            if not info.get("ready"):
                raise TemplateError(f"the template did not start: {info}")
            if info.get("threads") != 1 or not info.get("protected"):
                raise TemplateError(f"the template cannot fork safely (threads: "
                                    f"{info.get('threads')}, protected: {info.get('protected')})")
            self.info = info
        return self.info

    # --- kernels ------------------------------------------------------------------------------
    def start_kernel(self, argv, *, env: dict, cwd: str, rlimits: dict, timeout: float) -> int:
        """Fork a kernel running ``ipykernel_launcher`` with ``argv``; its pid in the sandbox."""
        self.ready(timeout)
        reply = self.request("start", argv=list(argv), env=dict(env), cwd=cwd, rlimits=rlimits,
                             log=os.path.join(cwd, ".kernel.log"))
        self.served += 1
        return int(reply["pid"])

    def poll(self):
        """The kernel's exit code, or None while it runs."""
        reply = self.request("poll")
        return reply.get("status") if not reply.get("running") else None

    def signal(self, signum: int) -> None:
        self.request("signal", signum=int(signum))

    def reset(self) -> str:
        """Kill the kernel and all it started, wipe the sandbox; ``""`` when clean, else why not."""
        try:
            reply = self.request("reset")
        except TemplateError as exc:
            return str(exc)
        return "" if reply.get("clean") else (reply.get("why") or "not clean")

    def alive(self) -> bool:
        return self.process.poll() is None

    def kill(self) -> None:
        """Kill the sandbox and everything in it (its PID namespace dies with its first process)."""
        for kill in (lambda: os.killpg(self.process.pid, signal.SIGKILL),
                     lambda: self.process.kill()):
            try:
                kill()
                break
            except OSError:
                continue
        try:
            self.process.wait(timeout=5)
        except subprocess.TimeoutExpired:
            pass
        for handle in (self._chan, self._log):
            try:
                handle.close()
            except OSError:
                pass

    def new_workdir(self) -> str:
        return tempfile.mkdtemp(prefix="w-", dir=self.folder)


class TemplateProvisioner(LocalProvisioner):
    """jupyter_client's provisioner for a kernel forked by a :class:`Template`.

    The connection file and the command line are made by jupyter_client as for any local
    kernel (:class:`~jupyter_client.provisioning.LocalProvisioner`); the kernel is started,
    polled, signalled and killed through the template. ``on_stop`` is called once, by
    :meth:`stop`, with the reset's outcome.
    """

    template: Template | None = None
    rlimits: dict = {}
    startup_timeout: float = 60.0
    on_stop = None
    kernel_pid = None
    _status = None

    @property
    def has_process(self) -> bool:
        return self.kernel_pid is not None

    async def launch_kernel(self, cmd, **kwargs):
        assert self.template is not None
        self.kernel_pid = self.template.start_kernel(
            cmd, env=kwargs.get("env") or {}, cwd=kwargs.get("cwd") or self.template.folder,
            rlimits=self.rlimits, timeout=self.startup_timeout)
        return self.connection_info

    async def poll(self):
        if self.kernel_pid is None:
            return 0
        if self._status is None:
            try:
                self._status = self.template.poll()
            except TemplateError:
                self._status = -1  # a template that does not answer is treated as dead
        return self._status

    async def wait(self):
        while await self.poll() is None:
            import asyncio
            await asyncio.sleep(0.05)
        return self._status

    async def send_signal(self, signum: int) -> None:
        if self.kernel_pid is not None and self._status is None:
            try:
                self.template.signal(signum)
            except TemplateError:
                pass

    async def kill(self, restart: bool = False) -> None:
        await self.send_signal(signal.SIGKILL)

    async def terminate(self, restart: bool = False) -> None:
        await self.send_signal(signal.SIGTERM)

    def stop(self) -> str:
        """Kill the kernel and everything it started; ``""`` when the sandbox came back clean."""
        if self.template is None:
            return ""
        why = self.template.reset()
        self._status = self._status if self._status is not None else -9
        callback, self.on_stop = self.on_stop, None
        if callback is not None:
            callback(self.template, why)
        return why

"""Every stage's tutorial in a real JupyterLab, in headless Chromium: run all, nothing errors but the tagged
cells, the LaTeX is typeset by MathJax, a slider re-draws its figure.

Needs Debian's Chromium and Playwright (no browser download: ``executable_path``)::

    apt-get install chromium
    .venv/bin/pip install playwright pytest-playwright

Without them the test is skipped with that message. The server runs on 127.0.0.1 with a token,
isolated settings (no news, no autosave) and a temporary copy of tutorials/, so nothing is
written into the repository; every request to another host is blocked and recorded. About
10-30 s per notebook. Screenshots go to ``$SHOT_DIR`` (default: the temporary folder).
"""
import os
import re
import secrets
import shutil
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path
from urllib.parse import urlparse

import pytest

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = os.environ.get("CHROMIUM", "/usr/bin/chromium")
ENABLE = ("install Debian's Chromium and Playwright to run it: `apt-get install chromium` and "
          "`.venv/bin/pip install playwright pytest-playwright` (no browser download needed)")

if not os.path.exists(CHROMIUM):
    pytest.skip(f"browser test skipped: no Chromium at {CHROMIUM}; {ENABLE}",
                allow_module_level=True)
try:
    import pytest_playwright  # noqa: F401  (provides the page fixture)
    from playwright.sync_api import TimeoutError as PlaywrightTimeout
    from playwright.sync_api import expect
except ImportError:
    pytest.skip(f"browser test skipped: Playwright is not installed; {ENABLE}",
                allow_module_level=True)

from course_lib import notebooks as nbs  # noqa: E402

# pytest-playwright's own session fixture warns under recent pytest; not ours to fix
pytestmark = pytest.mark.filterwarnings("ignore:Session-scoped fixtures defined as instance methods")

IDLE = "Python 3 (ipykernel) | Idle"


def _load_scale() -> float:
    """How much slower than idle this machine runs now: the 1-minute load per core, at least 1.

    The browser's waits only guard against a hang, never time the work: each is its idle
    allowance times this factor (and ``COURSE_BROWSER_SLACK``, default 1), so a loaded machine
    waits longer instead of failing (issue 21: no test depends on wall time).
    """
    try:
        per_core = os.getloadavg()[0] / (os.cpu_count() or 1)
    except OSError:          # no load average on this platform
        per_core = 1.0
    return max(1.0, per_core) * float(os.environ.get("COURSE_BROWSER_SLACK", "1"))


def allowance(seconds: float) -> float:
    """A wait of ``seconds`` on an idle machine, in Playwright's milliseconds, scaled by load."""
    return seconds * 1000 * _load_scale()


def _timed_out(what: str, seconds: float) -> str:
    return (f"{what} did not happen within {allowance(seconds) / 1000:.0f} s (idle allowance "
            f"{seconds:.0f} s times the load factor {_load_scale():.1f}); if the machine is busier "
            "than its load average says, set COURSE_BROWSER_SLACK=3 and run again")
ERR = '.jp-OutputArea-output[data-mime-type="application/vnd.jupyter.stderr"]'
STAGES = sorted(p.stem for p in (ROOT / "tutorials").glob("*.ipynb"))


@pytest.fixture(scope="session")
def course_copy(tmp_path_factory):
    root = tmp_path_factory.mktemp("lab_course")
    shutil.copytree(ROOT / "tutorials", root / "tutorials")
    return root


@pytest.fixture(scope="session")
def lab(course_copy):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    token, state = secrets.token_hex(16), tempfile.mkdtemp(dir=os.environ.get("LAB_STATE_PARENT"))
    for ext, body in [("apputils-extension/notification", '{"fetchNews": "false", "checkForUpdates": false}'),
                      ("docmanager-extension/plugin", '{"autosave": false}'),   # no news toast; never save
                      ("notebook-extension/tracker", '{"windowingMode": "none"}')]:  # every cell in the DOM
        os.makedirs(os.path.dirname(f"{state}/settings/@jupyterlab/{ext}"), exist_ok=True)
        with open(f"{state}/settings/@jupyterlab/{ext}.jupyterlab-settings", "w") as fh:
            fh.write(body)
    cmd = [sys.executable, "-m", "jupyter", "lab", "--no-browser", "--ip=127.0.0.1", f"--port={port}",
           f"--IdentityProvider.token={token}", f"--ServerApp.root_dir={course_copy}",
           "--LabApp.news_url=None", "--LabApp.extension_manager=readonly",
           "--LabApp.check_for_updates_class=jupyterlab.NeverCheckForUpdate",
           f"--LabApp.workspaces_dir={state}/ws", f"--LabApp.user_settings_dir={state}/settings"]
    if os.geteuid() == 0:
        cmd.append("--allow-root")
    env = {k: v for k, v in os.environ.items() if k != "MPLBACKEND"}   # it leaks into kernels
    log = open(f"{state}/lab.log", "w")
    proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT,
                            env=dict(env, JUPYTER_RUNTIME_DIR=f"{state}/rt"))
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + allowance(60) / 1000
        while True:
            assert proc.poll() is None, open(f"{state}/lab.log").read()[-2000:]
            try:
                urllib.request.urlopen(f"{url}/api/status?token={token}", timeout=2)
                break
            except OSError:
                if time.monotonic() > deadline:
                    pytest.fail(_timed_out("JupyterLab's server to answer", 60) + "\n"
                                + open(f"{state}/lab.log").read()[-2000:])
                time.sleep(0.3)
        yield url, token
    finally:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
        log.close()
        shutil.rmtree(state, ignore_errors=True)


@pytest.fixture(scope="session")
def browser_type_launch_args(browser_type_launch_args):      # pytest-playwright
    return {**browser_type_launch_args, "executable_path": CHROMIUM,
            "args": ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                     "--disable-component-update", "--disable-sync", "--no-first-run"]}


@pytest.fixture(scope="session")
def browser_context_args(browser_context_args):
    return {**browser_context_args, "viewport": {"width": 1400, "height": 2000}}


@pytest.fixture
def run_all(page, lab):
    blocked = []

    def route(r):          # only our server may answer
        if urlparse(r.request.url).hostname == "127.0.0.1":
            r.continue_()
        else:
            blocked.append(r.request.url)
            r.abort()
    page.route("**/*", route)

    def _run(name):
        page.goto(f"{lab[0]}/lab/tree/{name}?reset&token={lab[1]}")
        status = page.locator("#jp-main-statusbar")
        expect(status).to_contain_text(IDLE, timeout=allowance(90))
        # clear the stored outputs first: their prompts would fool the wait below
        for top, item in [("Edit", "Clear Outputs of All Cells"), ("Run", "Run All Cells")]:
            page.locator(".lm-MenuBar-itemLabel", has_text=top).first.click()
            page.locator(".lm-Menu-itemLabel").get_by_text(item, exact=True).click()
        prompts = "[...document.querySelectorAll('.jp-NotebookPanel:not(.lm-mod-hidden) .jp-CodeCell .jp-InputPrompt')]"
        done = f"(() => {{ const ps = {prompts}; return ps.length > 0 && ps.every(e => /\\[\\d+\\]/.test(e.textContent)); }})()"
        stopped = (f"(document.querySelector('{ERR}') && !{prompts}.some(e => e.textContent.includes('*')))")
        try:                 # Run All halts at an error
            page.wait_for_function(f"() => {done} || {stopped}", timeout=allowance(240))
        except PlaywrightTimeout:
            pytest.fail(_timed_out(f"Run All of {name} to finish", 240))
        expect(status).to_contain_text(IDLE, timeout=allowance(90))
        try:    # a tagged error does not halt Run All: give the rest of the cells their turn
            page.wait_for_function(f"() => {done}", timeout=allowance(20))
        except PlaywrightTimeout:
            pass  # the assertions below say which cells did not run
        return page.locator(".jp-NotebookPanel:not(.lm-mod-hidden)")
    _run.blocked = blocked
    return _run


def expected_errors(stem):
    """The error names of the cells tagged raises-exception, from the committed notebook."""
    nb = nbs.read_notebook(ROOT / "tutorials" / f"{stem}.ipynb")
    names = []
    for cell in nb.cells:
        if "raises-exception" in cell.get("metadata", {}).get("tags", []):
            names += [o.ename for o in cell.get("outputs", []) if o.output_type == "error"]
    return names


def stored_outputs(stem):
    """The committed tutorial's stored outputs as one text (what it shows: plots, widgets)."""
    nb = nbs.read_notebook(ROOT / "tutorials" / f"{stem}.ipynb")
    return "\n".join(str(o) for c in nb.cells for o in c.get("outputs", []))


@pytest.mark.parametrize("stem", STAGES)
def test_stage_runs_in_jupyterlab(stem, run_all, page):
    expect.set_options(timeout=allowance(10))      # the default 5 s of every expect() below
    nb = run_all(f"tutorials/{stem}.ipynb")
    errors = nb.locator(ERR)
    expected = expected_errors(stem)
    texts = [errors.nth(i).text_content() or "" for i in range(errors.count())]
    assert len(texts) == len(expected), (
        f"{len(texts)} error/stderr outputs, {len(expected)} expected (the tagged cells):\n"
        + "\n---\n".join(t[:500] for t in texts))
    for name, text in zip(expected, texts):
        assert name in text, f"expected a {name} from the tagged cell, got:\n{text[:500]}"
    # every code cell ran, also after the failing ones
    prompts = nb.locator(".jp-CodeCell .jp-InputPrompt").all_text_contents()
    assert prompts and all(re.fullmatch(r"\[\d+\]:", p.strip()) for p in prompts), prompts

    expect(nb.locator(".jp-RenderedLatex mjx-container").first).to_be_visible()     # SymPy output
    expect(nb.locator(".jp-RenderedMarkdown mjx-container").first).to_be_visible()  # equations in text
    stored = stored_outputs(stem)
    if stem != "00_getting_started":
        assert "image/png" in stored, f"tutorials/{stem}.ipynb shows no plot"
        expect(nb.locator(".jp-RenderedImage img").first).to_be_visible()            # plots
    if 'class="animation"' in stored:
        expect(nb.locator(".jp-RenderedHTMLCommon .animation img").first).to_be_visible()
    if "application/vnd.jupyter.widget-view+json" not in stored:
        return          # a stage without a widget: nothing to move
    # a slider re-simulates and redraws: the widget's image changes
    slider = nb.locator(".widget-slider").first
    image = nb.locator(".widget-image").first
    expect(image).to_be_visible(timeout=allowance(30))
    before = image.get_attribute("src")
    readout = slider.locator(".widget-readout").inner_text()
    slider.locator(".noUi-handle").focus()
    page.keyboard.press("ArrowRight")
    expect(slider.locator(".widget-readout")).not_to_have_text(readout)
    page.wait_for_function("([el, src]) => el.getAttribute('src') !== src",
                           arg=[image.element_handle(), before], timeout=allowance(30))
    page.screenshot(path=os.path.join(os.environ.get("SHOT_DIR", tempfile.gettempdir()),
                                      f"{stem}.png"))
    # only the icon font of matplotlib's animation player is fetched from outside (and blocked)
    assert all("font-awesome" in u for u in run_all.blocked), run_all.blocked

"""The class report (``OUT/report.html``) in headless Chromium, opened from ``file://`` offline.

A batch of 40 records made by code (tests/class_records.py; grading 40 real notebooks would
take many minutes) is written as ``course grade`` writes it: records, gradebook, report. The
page is opened with the browser context offline and every request that is not the file itself
recorded: it must render from the file alone (its title, the per-question table with the
gradebook's means, the plots decoded), run no script, and fetch nothing. Needs what
tests/test_browser.py needs (Debian's Chromium and Playwright; skipped with the same message
without them). The screenshot goes to ``$SHOT_DIR/class_report.png`` (default: the temporary folder).
"""
import os
import statistics
import tempfile

import pytest

from test_browser import CHROMIUM, browser_type_launch_args  # noqa: F401  (skips without them)

from class_records import HOSTILE, assignment, gradebook, synthetic_records, write_batch  # noqa: E402

pytestmark = pytest.mark.filterwarnings("ignore:Session-scoped fixtures defined as instance methods")


@pytest.fixture(scope="session")
def browser_context_args(browser_context_args):
    return {**browser_context_args, "viewport": {"width": 1280, "height": 900}}


@pytest.fixture(scope="module")
def batch40(tmp_path_factory):
    out = tmp_path_factory.mktemp("report40") / "out"
    write_batch(out, synthetic_records(40), assignment())
    return out


def test_the_report_renders_offline_with_the_gradebooks_numbers(batch40, page):
    assert os.path.exists(CHROMIUM)
    requests = []
    page.on("request", lambda r: requests.append(r.url))
    page.context.set_offline(True)
    url = (batch40 / "report.html").resolve().as_uri()
    page.goto(url)
    page.wait_for_load_state("load")
    assert page.title() == "Class report: 01_small"
    # what the reader sees in the table: each mean is the gradebook's
    qids, rows = gradebook(batch40 / "gradebook.csv")
    shown = page.evaluate("""() => [...document.querySelectorAll('#scores tbody tr')].map(
        tr => [tr.dataset.question, tr.querySelector('td.mean').innerText,
               tr.querySelector('td.full').innerText])""")
    assert [q for q, _, _ in shown] == [*qids, "total"]
    points = {q.id: q.points for q in assignment().questions}
    points["total"] = float(rows[0]["max_points"])
    for qid, mean, full in shown:
        scores = [float(r[qid]) for r in rows]
        assert float(mean) == pytest.approx(statistics.fmean(scores), abs=1e-3), qid
        assert int(full) == sum(s == points[qid] for s in scores), qid
    # the plots are decoded images with a size, and there is no script at all
    images = page.evaluate("""() => [...document.images].map(i => [i.id, i.complete,
                                                                  i.naturalWidth])""")
    assert len(images) == 2 and all(done and width > 100 for _, done, width in images), images
    assert page.evaluate("() => document.scripts.length") == 0
    # the hostile name is shown as text, in the review list and the mistakes
    names = page.evaluate("""() => [...document.querySelectorAll('tr.time td:first-child')]
                                   .map(td => td.innerText)""")
    assert HOSTILE in names
    assert page.locator("tr.mistake").count() >= 4
    assert page.locator("#review-list tr.review").count() == 4
    page.screenshot(path=os.path.join(os.environ.get("SHOT_DIR", tempfile.gettempdir()),
                                      "class_report.png"), full_page=True)
    assert requests == [url], requests       # the file itself, nothing else

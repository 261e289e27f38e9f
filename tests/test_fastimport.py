"""course_lib._fastimport: jsonschema's IRI checker stays out, and notebooks still validate."""
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

PROBE = """
import sys
import course_lib._fastimport
import nbformat
nb = nbformat.read({path!r}, as_version=4)
nbformat.validate(nb)
bad = nbformat.v4.new_notebook()
bad.cells.append({{"cell_type": "code", "source": "x"}})       # no outputs, no metadata
try:
    nbformat.validate(bad)
    print("invalid notebook accepted")
except nbformat.ValidationError:
    print("ok", sys.modules["rfc3987_syntax"] is None)
"""


def test_nbformat_validates_without_the_iri_checker():
    path = str(ROOT / "tutorials" / "00_getting_started.ipynb")
    done = subprocess.run([sys.executable, "-c", PROBE.format(path=path)], capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.split() == ["ok", "True"], done.stdout


def test_nothing_is_changed_once_jsonschema_is_loaded(monkeypatch):
    from course_lib import _fastimport
    monkeypatch.setitem(sys.modules, "jsonschema", object())      # as if already imported
    monkeypatch.delitem(sys.modules, "rfc3987_syntax", raising=False)
    assert _fastimport.skip_iri_format_checker() is False
    assert "rfc3987_syntax" not in sys.modules

"""``import course_lib`` loads what every notebook needs; the check engine and the rest on first use.

Issue 23, item 2: the face (``course_lib/__init__.py``) leaves the modules of its ``_LAZY`` table
to its module ``__getattr__``; the families still register at import, and what they add to the
check engine's tables (the vehicle's quantities) arrives when that engine loads
(:func:`course_lib.models.catalogue.extend`). The platforms' kinematic checks never form the
platform's equations of motion. ``benchmarks/bench_import.py`` measures the time.
"""
import ast
import subprocess
import sys
from pathlib import Path

import pytest

import course_lib as cl
from course_lib.models import catalogue

ROOT = Path(__file__).resolve().parents[1]


def _fresh(code):
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    return done.stdout.strip().splitlines()[-1]


def test_import_leaves_the_lazy_modules_unloaded_until_first_use():
    out = _fresh(
        "import sys, course_lib as cl\n"
        "early = sorted(m for m in sys.modules if m.startswith('course_lib.') and "
        "m.split('.')[1] in cl._LAZY)\n"
        "assert not early, early\n"
        "assert 'course_lib.kinematics' not in sys.modules\n"
        "f = cl.check.vehicle.roll_gain   # the old door opens with the check engine\n"
        "from course_lib.check.analysis import QUANTITIES\n"
        "print(sorted({'roll_gain', 'steady_yaw_rate', 'raw_dae_rank'} - set(QUANTITIES)))\n")
    assert out == "[]"


def test_the_check_engine_imported_directly_gets_the_families_additions():
    # not through cl.check: `from course_lib.check import ...` first, as the grader does
    out = _fresh("from course_lib.check.analysis import QUANTITIES\n"
                 "import course_lib as cl\n"
                 "print('roll_gain' in QUANTITIES, cl.check.vehicle.__name__)")
    assert out == "True course_lib.check.vehicle"


def test_every_lazy_name_is_imported_plainly_by_the_loader():
    # tests/test_layering.py reads imports with ast: each lazy module must appear as one
    tree = ast.parse((ROOT / "course_lib" / "__init__.py").read_text(encoding="utf-8"))
    loader = next(n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == "_load")
    imported = {a.name for n in ast.walk(loader) if isinstance(n, ast.ImportFrom) and n.level == 1
                and n.module is None for a in n.names}
    assert imported == set(cl._LAZY)
    assert set(cl._LAZY) <= set(cl.__all__)


def test_an_unknown_attribute_says_so():
    with pytest.raises(AttributeError, match="no attribute 'no_such_thing'"):
        cl.no_such_thing  # noqa: B018


def test_extend_fills_a_loaded_table_now_and_a_later_one_when_ready():
    got = []
    catalogue.extend("test-table", lambda t: got.append(("late", dict(t))), family="a")
    catalogue.extend("test-table", lambda t: got.append(("late again", dict(t))), family="a")
    assert got == []                      # not loaded yet; the second call replaced the first
    table = {"x": 1}
    catalogue.ready("test-table", table)
    assert got == [("late again", {"x": 1})]
    catalogue.extend("test-table", lambda t: t.update(y=2), family="b")
    assert table == {"x": 1, "y": 2}      # loaded: filled at once


def test_extend_refuses_what_is_not_a_function():
    with pytest.raises(TypeError, match="fill must be a function of the table, got dict "
                                        r"\(registering the vehicle family\)"):
        catalogue.extend("quantities", {"roll_gain": None}, family="vehicle")


def test_registering_again_changes_nothing():
    from course_lib import families
    from course_lib.check.analysis import QUANTITIES
    before = list(QUANTITIES), dict(catalogue.public())
    families.register_all()
    assert (list(QUANTITIES), dict(catalogue.public())) == before


def test_a_platform_kinematic_check_forms_no_equations_of_motion():
    sys.path.insert(0, str(ROOT / "tests"))
    import stage04_answers as A
    model = cl.three_rrr()
    right = cl.check.leg_inverse_kinematics(A.leg_angle(0), model)
    wrong = cl.check.leg_inverse_kinematics(A.leg_angle(0, mode=-1), model)
    assert (right.status, wrong.status) == ("pass", "fail")
    assert model._eom is None
    from course_lib.check.reference import ModelReference, model_reference
    assert isinstance(model_reference(model), ModelReference)

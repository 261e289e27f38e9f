"""Session-wide test configuration: the test tiers, the order of the run, nbval's check records.

Tiers (markers registered in pyproject.toml), applied here to every collected item so that no
test file has to carry them (and a new test file lands in the right tier by its name alone):

=========  ==================================================  ===================================
marker     which items                                         why
=========  ==================================================  ===================================
kernel     nbval's notebook cells; the files matching          a kernel costs seconds to start and
           KERNEL_FILES (all grading tests but PURE_FILES);    a notebook tens of seconds to run
           any test using a fixture in KERNEL_FIXTURES
browser    the files in BROWSER_FILES                          a real JupyterLab in Chromium
slow       the files in SLOW_FILES                             benchmark smoke runs: minutes
           the tests in SLOW_TESTS                             each over ~1.5 s on a 2-core
                                                               machine (swing-ups, corpora, the
                                                               platforms' dynamics, C builds)
=========  ==================================================  ===================================

``python3 tasks.py test --quick`` deselects all three (``-m "not slow and not kernel and not
browser"``) and runs the rest on two processes; ``python3 tasks.py test`` runs everything. In a
run that leaves the kernel tier out, a test that starts a Jupyter kernel anyway fails with a
message naming the fix (jupyter_client's ``start_kernel`` is replaced for the run).

Order: the real-browser tests run last (Playwright's sync API leaves an asyncio event loop
running in the main thread, after which nbclient -- nbval, the exercise and grading tests --
cannot start its own), and the tests that read a solution's check records
(``solution_records``, tests/conftest.py) run after nbval has executed the solutions, so that
they read the records of nbval's run instead of executing each solution once more: after the
last cell of a solution notebook, its kernel writes ``course_lib.check.REGISTRY`` to a file
(:func:`pytest_runtest_teardown`).
"""
import json
import tempfile
from fnmatch import fnmatch
from pathlib import Path

import pytest

import tasks

ROOT = Path(__file__).resolve().parent

# test files (fnmatch patterns) that start kernels: every grading test does, unless listed pure
KERNEL_FILES = {"test_grading*.py"}
PURE_FILES = {"test_grading_wire.py", "test_grading_provenance.py", "test_grading_as_seen_rules.py",
              "test_grading_report.py", "test_grading_manual.py"}
BROWSER_FILES = {"test_browser.py", "test_browser_report.py"}
SLOW_FILES = {"test_benchmarks.py"}
# single tests (file::function, fnmatch; parameters ignored) that take over ~1.5 s each: the full
# run holds them, the quick tier (daily work) leaves them out. Measured with
# `pytest -m "not slow and not kernel and not browser" -n 1 --durations=80`; together they were
# half of the quick tier's CPU time. tests/test_tiers.py checks each names a test that exists.
SLOW_TESTS = (
    "test_lazy_import.py::test_import_leaves_the_lazy_modules_unloaded_until_first_use",
    "test_lazy_import.py::test_the_check_engine_imported_directly_gets_the_families_additions",
    "test_stage0[3-7]_as_seen.py::test_grade_is_the_verdict_seen",
    "test_stage0[3-7]_as_seen.py::test_corpus_is_large_enough",
    "test_graded_as_seen.py::test_corpus_is_large_enough",
    "test_stage06_claims.py::test_swing_up_stalls_near_the_stated_angle_*",
    "test_stage06_claims.py::test_the_gain_grid_as_stated",
    "test_control.py::test_the_batch_grid_equals_solve_ivp_pair_by_pair",
    "test_open_tree_mass_matrix.py::test_*",          # forming the 3-RPR's equations: ~10 s
    "test_stage08_claims.py::test_the_tracking_errors_as_stated",
    "test_stage03_claims.py::test_the_computed_torque_reproduces_the_crank_motion",
    "test_stage03_claims.py::test_pinocchio_and_our_four_bar_agree_over_the_free_swing",
    "test_four_bar.py::test_constrained_accelerations_agree_with_pinocchio",
    "test_stage03_claims.py::test_drift_and_its_cure",
    "test_stage03_claims.py::test_each_route_to_the_torque_*",
    "test_stage04_claims.py::test_each_route_to_det_a_*",
    "test_stage04_claims.py::test_the_free_response_stops_at_the_singularity_it_says",
    "test_platform_dynamics.py::test_free_response_stops_with_a_message_*",
    "test_stage04_checks.py::test_reduced_mass_matrix_gives_the_kinetic_energy_of_every_body",
    "test_stage04_checks.py::test_free_response_time_is_stable_over_solver_settings_*",
    "test_stage05_claims.py::test_the_arm_convention_and_the_back_emf",
    "test_stage07_claims.py::test_long_compiled_runs_agree_after_1000_s",
    "test_stage07_claims.py::test_the_roll_animation_states_its_exaggeration_*",
    "test_stage07_claims.py::test_the_two_parameter_sets_as_the_tutorial_states",
    "test_stage_claims.py::test_the_shortest_period_is_at_a_equal_sqrt_i_over_m",
    "test_stage_claims.py::test_animations_are_wide_smooth_and_need_no_network",
    "test_stage_claims.py::test_sensitivity_to_the_start_as_stated",
    "test_parallel.py::test_gravity_load_is_the_gradient_of_the_potential_along_the_loops",
    "test_parallel.py::test_kinetic_energy_and_reduced_mass_matrix_match_a_hand_derivation",
    "test_parallel.py::test_free_motion_conserves_energy_and_keeps_the_loops_closed",
    "test_parallel.py::test_multipliers_are_the_pin_forces_newton_euler_of_the_platform",
    "test_platform_dynamics.py::test_inverse_dynamics_torques_drive_the_forward_simulation_*",
    "test_platform_dynamics.py::test_tracking_controller_keeps_the_platform_within_1_mm_*",
    "test_platform_dynamics.py::test_inverse_dynamics_matches_newton_euler_of_each_body",
    "test_control.py::test_swing_up_*",
    "test_control.py::test_controllable_upright_and_not_without_the_arm",
    "test_solvers.py::test_compiled_loop_matches_python_fixed_step_over_10_s",
    "test_cli.py::test_the_course_command_checks_the_committed_exercises",
    "test_four_bar.py::test_inverse_dynamics_torque_reproduces_the_crank_motion",
    "test_statespace.py::test_reduced_mass_matrix_is_symmetric_positive_definite_*",
    "test_statespace.py::test_a_constrained_eom_is_simulated_through_its_statespace",
    "test_statespace.py::test_the_compiled_saddle_point_solve_equals_the_python_one",
    "test_codegen.py::test_missing_compiler_falls_back_to_python_with_one_message",
    "test_codegen.py::test_rhs_matches_independent_solve",
    "test_codegen.py::test_compiled_chain_conserves_energy_and_follows_the_python_trajectory",
    "test_codegen.py::test_auto_backend_is_chosen_by_model_size",
    "test_eom.py::test_lagrange_with_a_loop_closure_matches_the_generated_four_bar",
    "test_soundness_stage04_06.py::test_leg_closure_soundness",
    "test_dae.py::test_ida_follows_the_reduced_vehicle_over_10_s",
    "test_dae.py::test_four_bar_through_the_general_reduction_equals_stage_03_at_random_states",
    "test_kinematics_parallel.py::test_mode_count_over_random_geometries_including_none_and_six",
    "test_vehicle.py::test_numeric_elimination_equals_the_symbolic_one",
    "test_diagnosis_margin.py::test_a_missing_inertia_term_is_not_numbers",
    "test_stage06_check.py::test_rounding_that_barely_changes_the_loop_passes_and_one_percent_fails",
    # second measurement (-n 2 --durations=0, tests of 2 s and more per function in all)
    "test_parallel.py::test_constant_inputs_work_energy_balance_under_gravity",
    "test_parallel.py::test_cut_open_tree_agrees_with_pinocchio",
    "test_tiers.py::test_the_stream_option_deselects_the_other_streams_items",
    "test_tiers.py::test_a_kernel_started_outside_the_kernel_tier_fails_with_the_fix",
    "test_graded_as_seen.py::test_grade_is_the_verdict_seen",
    "test_solvers.py::test_compiled_adaptive_takes_scipys_steps",
    "test_statespace.py::test_reduced_accelerations_agree_with_the_saddle_point_solve",
    "test_statespace.py::test_a_constrained_model_simulates_through_statespace_*",
    "test_viz.py::test_animation_is_small_html_with_one_image_per_frame",
    "test_pendulum.py::test_chain_agrees_with_pinocchio",
    "test_stage06_claims.py::test_the_hanging_gain_lets_the_pendulum_fall_*",
    "test_soundness_stage04_06.py::test_platform_jacobian_soundness",
    "test_soundness_stage04_06.py::test_lqr_gain_soundness",
    "test_diagnosis_margin.py::test_the_permuted_state_and_the_transpose_are_named",
    "test_stage04_claims.py::test_torques_grow_like_one_over_det_a_and_change_sign",
    "test_kinematics_parallel.py::test_number_of_assembly_modes_equals_the_real_roots_*",
    "test_mutations.py::test_numeric_split_matches_the_symbolic_one",
    "test_fastimport.py::test_nbformat_validates_without_the_iri_checker",
    "test_stage04_checks.py::test_leg_ik_slider_of_the_3prr",
    "test_codegen.py::test_c_source_compiles_and_matches_python",
    "test_release.py::test_release_command_writes_and_reports",
    # issue 23 (the compiled loop in simulate; 5-7 s each at a load of 13 on two cores)
    "test_simulate.py::test_compiled_four_bar_through_its_statespace",
    "test_simulate.py::test_compiled_chain_run_is_scipys_run_and_conserves_energy",
    "test_simulate.py::test_what_the_compiled_loop_does_not_run_is_said",
)
# fixtures (tests/conftest.py) that execute notebooks: a test using one is a kernel test
KERNEL_FIXTURES = {"solution_records", "solution_assignment", "run_notebook"}

# Where nbval's runs of the solutions leave their check records: <dir>/<stem>.json
RECORDS_DIR = pytest.StashKey[Path]()

# Run in a solution's kernel after its last cell (``{path!r}`` is the file to write).
REPORT = ("import json as _json, course_lib as _cl\n"
          "with open({path!r}, 'w', encoding='utf-8') as _fh:\n"
          "    _json.dump(_cl.check.REGISTRY, _fh, default=str)")


def _is_nbval(item) -> bool:
    return type(item).__name__ == "IPyNbCell"


def tier(item):
    """The markers ``item`` belongs to (a set of names)."""
    name = item.path.name if getattr(item, "path", None) is not None else ""
    found = set()
    fixtures = set(getattr(item, "fixturenames", ()))
    kernel_file = name not in PURE_FILES and any(fnmatch(name, pat) for pat in KERNEL_FILES)
    if _is_nbval(item) or kernel_file or KERNEL_FIXTURES & fixtures:
        found.add("kernel")
    if name in BROWSER_FILES:
        found.add("browser")
    if name in SLOW_FILES or is_slow_test(name, getattr(item, "originalname", None)
                                          or getattr(item, "name", "")):
        found.add("slow")
    return found


def is_slow_test(file_name: str, function: str) -> bool:
    """Whether ``file_name::function`` (parameters ignored) matches one of SLOW_TESTS."""
    node = f"{file_name}::{function.split('[')[0]}"
    return any(fnmatch(node, pattern) for pattern in SLOW_TESTS)


KERNEL_GUARD = pytest.StashKey[pytest.MonkeyPatch]()
NOT_IN_TIER = ("this test starts a Jupyter kernel but is not in the kernel tier, which this run "
               "leaves out: add its file to KERNEL_FILES (or its fixture to KERNEL_FIXTURES) in "
               "the root conftest.py")


def _refuse_kernels(config):
    """In a run without the kernel tier (``--quick``), starting a kernel fails with the fix."""
    from jupyter_client import manager

    def refuse(*args, **kwargs):
        raise RuntimeError(NOT_IN_TIER)

    async def refuse_async(*args, **kwargs):
        raise RuntimeError(NOT_IN_TIER)

    guard = pytest.MonkeyPatch()
    guard.setattr(manager.KernelManager, "start_kernel", refuse)
    guard.setattr(manager.AsyncKernelManager, "start_kernel", refuse_async)
    config.stash[KERNEL_GUARD] = guard


def pytest_report_header(config):
    """Which BLAS kernel this run uses: a stored output that differs between kernels is a bug."""
    try:
        import numpy  # noqa: F401  (loads its BLAS)
        from threadpoolctl import threadpool_info
    except ImportError:
        return "BLAS: threadpoolctl is not installed (a test extra), kernel unknown"
    blas = [f"{i.get('internal_api')} {i.get('version')} kernel {i.get('architecture')}, "
            f"{i.get('num_threads')} threads" for i in threadpool_info() if i.get("user_api") == "blas"]
    import os
    forced = {k: os.environ[k] for k in ("OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE") if k in os.environ}
    return f"BLAS: {'; '.join(blas) or 'none loaded yet'}" + (f" (set: {forced})" if forced else "")


def pytest_addoption(parser):
    parser.addoption("--course-stream", default=None, choices=sorted(tasks.STREAMS),
                     help="run only the items of this stream of `tasks.py test` "
                          "(tasks.stream_of decides each item's stream)")


def _relative(item) -> str:
    path = getattr(item, "path", None)
    if path is None:
        return ""
    try:
        return Path(path).resolve().relative_to(ROOT).as_posix()
    except ValueError:          # outside the course (a test's own tmp_path): by its file name
        return f"tests/{Path(path).name}"


def pytest_configure(config):
    config.stash[RECORDS_DIR] = Path(tempfile.mkdtemp(prefix="course-records-"))
    if "not kernel" in (config.option.markexpr or ""):
        _refuse_kernels(config)


def pytest_unconfigure(config):
    guard = config.stash.get(KERNEL_GUARD, None)
    if guard is not None:
        guard.undo()


@pytest.fixture(scope="session")
def registry_report() -> str:
    """Code that writes ``course_lib.check.REGISTRY`` as JSON to ``{path}`` (``.format(path=)``)."""
    return REPORT


@pytest.fixture(scope="session")
def nbval_records_dir(pytestconfig) -> Path:
    """The folder where nbval's run of ``solutions/<stem>.ipynb`` left ``<stem>.json``."""
    return pytestconfig.stash[RECORDS_DIR]


@pytest.hookimpl(tryfirst=True)          # markers in place before -m deselects by them
def pytest_collection_modifyitems(session, config, items):
    groups = ([], [], [])                   # the rest, the readers of nbval's records, browser
    stream, other = config.getoption("--course-stream", None), []
    for item in items:
        tiers = tier(item)
        for marker in sorted(tiers):
            item.add_marker(marker)
        if stream is not None and tasks.stream_of(_relative(item), tiers) != stream:
            other.append(item)
            continue
        reader = "solution_records" in getattr(item, "fixturenames", ())
        groups[2 if "browser" in tiers else 1 if reader else 0].append(item)
    items[:] = [it for group in groups for it in group]
    if other:
        config.hook.pytest_deselected(items=other)


def _solution_stem(item):
    path = getattr(item, "path", None)
    if not _is_nbval(item) or path is None or path.parent != ROOT / "solutions":
        return None
    return path.stem


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_teardown(item, nextitem):
    """After the last cell of a solution under nbval, save its check records (kernel still up)."""
    stem = _solution_stem(item)
    if stem is None or (nextitem is not None and nextitem.parent is item.parent):
        return
    kernel = getattr(item.parent, "kernel", None)
    if kernel is None or not kernel.is_alive():
        return
    target = item.config.stash[RECORDS_DIR] / f"{stem}.json"
    partial = target.with_suffix(".part")
    try:
        msg_id = kernel.execute_cell_input(REPORT.format(path=str(partial)), allow_stdin=False)
        kernel.await_reply(msg_id, timeout=60)
        json.loads(partial.read_text(encoding="utf-8"))        # complete and readable
        partial.replace(target)
    except Exception:  # noqa: BLE001 -- without the records the readers execute the solution
        partial.unlink(missing_ok=True)

"""Isolation: a broken FMU (Faulty.fmu, built from tests/fixtures/faulty) crashes, hangs, returns
NaN or fmi2Error inside a worker process; the analysis gets a specific error naming the FMU, the
call and the FMI function, and keeps working. Also: the isolated system computes exactly what
the in-process one does (same code, other process), and what the policy isolates by default."""
from __future__ import annotations

import os
import pickle
import signal
import tempfile
import threading
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from fixtures.faulty_fmu import faulty_fmu

from continuation import ContinuationOptions, Steps, continue_equilibrium
from harness import errors
from harness.analysis import BranchRequest, run_sweep
from harness.errors import (FmiCallError, FmuCrashError, FmuError, FmuTimeoutError, NonFiniteError,
                            UnknownVariableError)
from harness.fmi import archive
from harness.fmi.fmu import FmuModel
from harness.fmi.isolation import IsolatedFmuSystem, IsolationOptions, open_system, should_isolate
from harness.fmi.system import FmuSystem
from harness.settle import SettleOptions, settle
from harness.verify import VerifyOptions, VerifyRequest, run_verify

CACHE = Path(__file__).parent / ".cache"
FAULTS = {"segfault": 1, "abort": 2, "hang": 3, "nan": 4, "error": 5, "nan_der": 6}
X0, K = np.array([1.0, 0.0]), np.array([4.0])
# fmi2ExitInitializationMode is evaluation 1, so the k-th f call is evaluation k + 1.
FAULT_AT = 4
QUICK = IsolationOptions(call_timeout=0.5)


@pytest.fixture(scope="module")
def faulty() -> Path:
    return faulty_fmu(CACHE)


def broken(path: Path, fault: str, at: int = FAULT_AT, options: IsolationOptions = QUICK) -> IsolatedFmuSystem:
    return IsolatedFmuSystem(path, ["k"], start_values={"fault": FAULTS[fault], "fault_at": at},
                             options=options)


@pytest.fixture
def private_tmp(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """Worker folders (and the extraction inside them) go to tmp_path, to check none is left."""
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    return tmp_path


def gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    return False


# ---- a dead or hung worker ---------------------------------------------------------------------

@pytest.mark.parametrize("fault, signal_name", [("segfault", "SIGSEGV"), ("abort", "SIGABRT")])
def test_a_crash_in_a_call_is_a_crash_error_naming_fmu_call_function_signal_and_log(
        faulty, private_tmp, fault, signal_name):
    system = broken(faulty, fault)
    kept = [system.f(X0, K) for _ in range(FAULT_AT - 2)]  # evaluations 2 and 3 are fine
    with pytest.raises(FmuCrashError) as info:
        system.f(X0, K)
    exc = info.value
    assert (exc.path, exc.call, exc.fmi_function, exc.signal) == (faulty, "f", "fmi2GetDerivatives", signal_name)
    assert f"Faulty: injected fault {FAULTS[fault]} at evaluation {FAULT_AT}" in exc.log  # its stderr
    assert str(exc).startswith(f"{faulty}: the FMU crashed its worker process (killed by {signal_name}) "
                               "in fmi2GetDerivatives during f;")
    np.testing.assert_array_equal(kept, [[0.0, -4.0]] * 2)  # what was computed stays
    assert gone(system.pid) and list(private_tmp.iterdir()) == []  # no process, no files left
    with pytest.raises(FmuError, match="worker died earlier"):
        system.f(X0, K)
    system.restart()  # a new worker, a fresh copy of the binary: the fault is FAULT_AT away again
    np.testing.assert_array_equal(system.f(X0, K), [0.0, -4.0])
    # counters count answered calls, summed over workers: 2 before the crash + 1 after restart
    assert system.counters.f == 3
    system.close()
    assert list(private_tmp.iterdir()) == []


def test_a_crash_while_opening_names_the_initialisation(faulty, private_tmp):
    with pytest.raises(FmuCrashError) as info:
        broken(faulty, "segfault", at=1)
    assert info.value.call.startswith("open")
    assert info.value.fmi_function == "fmi2ExitInitializationMode"
    assert list(private_tmp.iterdir()) == []


def test_a_crash_inside_a_jacobian_names_the_directional_derivative(faulty):
    system = broken(faulty, "segfault", at=2)  # the first column of the first Jacobian
    with pytest.raises(FmuCrashError) as info:
        system.jac_x(X0, K)
    assert (info.value.call, info.value.fmi_function) == ("jac_x", "fmi2GetDirectionalDerivative")


def test_a_hang_is_killed_at_the_time_limit(faulty, private_tmp):
    system = broken(faulty, "hang")
    system.f(X0, K)
    system.f(X0, K)
    start = time.perf_counter()
    with pytest.raises(FmuTimeoutError) as info:
        system.f(X0, K)
    waited = time.perf_counter() - start
    # the limit, plus killing and reaping the worker (milliseconds; 2 s for a loaded machine)
    assert QUICK.call_timeout <= waited < QUICK.call_timeout + 2.0
    assert (info.value.limit, info.value.call, info.value.fmi_function) == (0.5, "f", "fmi2GetDerivatives")
    assert isinstance(info.value, TimeoutError)
    assert gone(system.pid) and list(private_tmp.iterdir()) == []


def test_ctrl_c_during_a_hung_call_returns_at_once_and_stops_the_worker(faulty):
    system = broken(faulty, "hang", at=2, options=IsolationOptions(call_timeout=60.0))
    main = threading.main_thread().ident
    timer = threading.Timer(0.3, signal.pthread_kill, (main, signal.SIGINT))
    start = time.perf_counter()
    timer.start()
    with pytest.raises(KeyboardInterrupt):
        system.f(X0, K)
    assert time.perf_counter() - start < 5.0  # not the 60 s limit
    assert gone(system.pid)


def test_the_parent_keeps_working_after_a_crash(faulty, trailing_wheel_fmu):
    with FmuModel(trailing_wheel_fmu) as model:  # an FMU loaded in this process
        in_process = FmuSystem(model, ["V"])
        before = in_process.f([0.01, 0.2, 30.0], [5.0])
        with pytest.raises(FmuCrashError):
            broken(faulty, "segfault", at=2).jac_x(X0, K)
        np.testing.assert_array_equal(in_process.f([0.01, 0.2, 30.0], [5.0]), before)


# ---- errors the FMU reports: the same exceptions as in process --------------------------------

def both(path: Path, fault: str, at: int):
    """The in-process and the isolated system on the same broken FMU."""
    model = FmuModel(path, start_values={"fault": FAULTS[fault], "fault_at": at})
    return model, FmuSystem(model, ["k"]), broken(path, fault, at)


@pytest.mark.parametrize("fault, call, kind, text", [
    # our wrapper refuses to hand out NaN derivatives: fmi2Error with a message
    ("nan_der", lambda s: s.f(X0, K), FmiCallError, "non-finite derivative der(x1)"),
    # NaN that does come through (directional derivatives, outputs) is caught by the harness
    ("nan", lambda s: s.jac_x(X0, K), NonFiniteError, "non-finite directional derivative"),
    ("nan", lambda s: s.outputs(X0, K, ["y"]), NonFiniteError, "non-finite outputs [nan] of ['y']"),
])
def test_nan_gives_the_same_specific_error_isolated_and_in_process(faulty, fault, call, kind, text):
    model, local, isolated = both(faulty, fault, at=2)
    with model, isolated:
        for system in (local, isolated):
            with pytest.raises(kind) as info:
                call(system)
            assert text in str(info.value) and info.value.path == faulty


def test_fmi2_error_after_n_calls_is_an_fmi_call_error_and_the_worker_lives_on(faulty, caplog):
    model, local, isolated = both(faulty, "error", at=FAULT_AT)
    with model, isolated:
        for system in (local, isolated):
            for _ in range(FAULT_AT - 2):
                system.f(X0, K)
            with pytest.raises(FmiCallError) as info:
                system.f(X0, K)
            assert info.value.function == "fmi2GetDerivatives"
            assert info.value.log == [f"[logStatusError] injected failure at evaluation {FAULT_AT}"]
        assert isolated.counters.resets == 0  # the failed call itself does not reset
        with pytest.raises(FmiCallError, match="injected failure"):
            isolated.f(X0, K)  # the fault persists: the recovery's re-initialisation fails too
        assert isolated.counters.resets == 1
    # the FMU's log reached this process's logging, at error level
    assert any(r.name == "harness.fmu.Faulty" and r.levelname == "ERROR"
               and "injected failure" in r.getMessage() for r in caplog.records)


def test_every_harness_error_crosses_the_process_boundary_intact(faulty):
    samples = [FmiCallError(faulty, "fmi2SetReal", 3, ["[x] bad"], variable="k", context="ctx"),
               UnknownVariableError(faulty, "kk", ["k", "c"]),
               FmuCrashError(faulty, "killed by SIGSEGV", "f", "fmi2GetDerivatives", ["a"], "SIGSEGV"),
               FmuTimeoutError(faulty, 2.0, "jac_x", "", []),
               errors.FmuFileNotFoundError(faulty, "no such file or folder")]
    for exc in samples:
        copy = pickle.loads(pickle.dumps(exc))
        assert type(copy) is type(exc) and str(copy) == str(exc) and copy.__dict__ == exc.__dict__


def test_a_refused_start_value_comes_back_as_the_specific_error(faulty):
    with pytest.raises(UnknownVariableError, match="did you mean 'fault'"):
        IsolatedFmuSystem(faulty, ["k"], start_values={"faults": 1.0})


# ---- the isolated system is the same System ------------------------------------------------------

def test_isolated_trailing_wheel_computes_exactly_what_the_in_process_one_does(trailing_wheel_fmu):
    x, p = np.array([0.01, 0.2, 30.0]), np.array([5.0])
    with FmuModel(trailing_wheel_fmu) as model, IsolatedFmuSystem(trailing_wheel_fmu, ["V"]) as isolated:
        local = FmuSystem(model, ["V"])
        for name in ("n", "state_names", "parameter_names", "jacobian_method"):
            assert getattr(isolated, name) == getattr(local, name)
        np.testing.assert_array_equal(isolated.nominals, local.nominals)
        # the same binary and the same code in another process: bit for bit
        for method in ("f", "jac_x", "jac_p"):
            np.testing.assert_array_equal(getattr(isolated, method)(x, p), getattr(local, method)(x, p))
        # a periodic orbit's batch, in one request
        X = np.array([x, 2 * x, -x])
        for a, b in zip(isolated.linearise_many(X, p), local.linearise_many(X, p)):
            np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(isolated.outputs(x, p, ["Mz"]), local.outputs(x, p, ["Mz"]))
        np.testing.assert_array_equal(isolated.start_state(p), local.start_state(p))
        assert isolated.counters.as_dict() == model.counters.as_dict()
        # settling and a continuation run on it unchanged (what run_branch does); a short
        # simulation, since each of its thousands of f calls is a round trip
        short = SettleOptions(t_max=0.5, newton_first=False)
        eq_local, eq_isolated = settle(local, [3.0], short), settle(isolated, [3.0], short)
        assert eq_isolated.success and eq_isolated.t_settle > 0.0
        np.testing.assert_array_equal(eq_isolated.x, eq_local.x)
        options = ContinuationOptions(parameter="V", p_min=1.0, p_max=12.0,
                                      steps=Steps(ds=0.5, ds_max=1.0, max_points=60))
        b_local = continue_equilibrium(local, eq_local.x, [3.0], options)
        b_isolated = continue_equilibrium(isolated, eq_isolated.x, [3.0], options)
        np.testing.assert_array_equal(b_isolated.p, b_local.p)
        assert [s.label for s in b_isolated.special] == [s.label for s in b_local.special]


def test_a_vendor_fmu_runs_isolated_like_in_process(vendor_fmus):
    path = vendor_fmus["MassSpringSystem"]
    with FmuModel(path) as model, IsolatedFmuSystem(path) as isolated:
        local = FmuSystem(model)
        x = model.initial_states + 0.1
        np.testing.assert_array_equal(isolated.f(x, []), local.f(x, []))
        np.testing.assert_array_equal(isolated.jac_x(x, []), local.jac_x(x, []))


# ---- the default policy ---------------------------------------------------------------------

def test_only_fmus_built_by_fmubif_run_in_process_by_default(faulty, trailing_wheel_fmu, vendor_fmus):
    assert not should_isolate(archive.check_fmu(trailing_wheel_fmu))  # generationTool="fmubif"
    assert should_isolate(archive.check_fmu(faulty))  # says another tool made it
    assert should_isolate(archive.check_fmu(vendor_fmus["MassSpringSystem"]))  # OpenModelica
    with open_system(trailing_wheel_fmu, ["V"]) as ours, open_system(faulty, ["k"]) as theirs:
        assert isinstance(ours, FmuSystem) and isinstance(theirs, IsolatedFmuSystem)
        assert ours.model.guid == archive.check_fmu(trailing_wheel_fmu).guid
        assert theirs.model.model_name == "Faulty"
    with open_system(trailing_wheel_fmu, ["V"], isolate=True) as forced:
        assert isinstance(forced, IsolatedFmuSystem)


def test_a_sweep_records_a_crashed_and_a_hung_branch_and_computes_the_others(faulty):
    request = BranchRequest(fmu=faulty, parameter="k", start=1.0, stop=5.0, points=60,
                            values={"fault_at": 3}, isolation=IsolationOptions(call_timeout=2.0))
    # evaluation 3 falls inside the settling Newton iterations (1 is the initialisation), so
    # the branch has no points and is recorded as failed
    sweep = run_sweep(request, "fault", [0.0, FAULTS["segfault"], FAULTS["hang"], 0.0])
    assert [run.branch.fixed["fault"] for run in sweep.runs] == [0.0, 0.0]
    assert [failure["fault"] for failure in sweep.failed] == [1.0, 3.0]
    assert "killed by SIGSEGV" in sweep.failed[0]["error"]
    assert "time limit of 2 s" in sweep.failed[1]["error"]


# ---- what isolation costs --------------------------------------------------------------------

def per_call(call, batches: int = 5, size: int = 200) -> float:
    """Seconds per call: the best of a few batches, so that a busy machine's pauses drop out."""
    call()
    best = np.inf
    for _ in range(batches):
        start = time.perf_counter()
        for _ in range(size):
            call()
        best = min(best, (time.perf_counter() - start) / size)
    return best


def test_isolation_overhead_is_a_round_trip_per_call(trailing_wheel_fmu, capsys):
    """Printed with -s. Bound: a call costs one message each way (~0.1 ms), nothing like a
    worker start (~0.3 s); 2 ms leaves room for a loaded two-core machine."""
    x, p = np.array([0.01, 0.2, 30.0]), np.array([5.0])
    with FmuModel(trailing_wheel_fmu) as model, IsolatedFmuSystem(trailing_wheel_fmu, ["V"]) as isolated:
        local = FmuSystem(model, ["V"])
        rows = []
        for method in ("f", "jac_x", "jac_p"):
            t_local = per_call(lambda: getattr(local, method)(x, p))
            t_isolated = per_call(lambda: getattr(isolated, method)(x, p))
            rows.append((method, t_local, t_isolated))
            assert t_isolated - t_local < 2e-3, (method, t_local, t_isolated)
    with capsys.disabled():
        print("\nTrailingWheel, seconds per call    in process   isolated   ratio   overhead")
        for method, a, b in rows:
            print(f"  {method:<32} {a * 1e6:8.1f} us {b * 1e6:8.1f} us {b / a:6.1f}x {(b - a) * 1e6:7.1f} us")


def test_verify_records_a_crashed_and_a_hung_run_and_computes_the_others(faulty, tmp_path):
    """Time-domain runs isolate as sweeps do (Faulty says another tool made it): a run whose
    FMU segfaults or hangs is a failed run naming the signal or the time limit, the other runs
    are computed and written; an isolated FMU runs on Model Exchange (through its worker), and
    demanding Co-Simulation for it is refused before any run."""
    options = VerifyOptions(t_end=1.0, samples=400, settle=SettleOptions(t_max=0.0))
    request = VerifyRequest(faulty, (("k", (4.0,)), ("fault", (0.0, FAULTS["segfault"], FAULTS["hang"]))),
                            {"fault_at": 20}, options, isolation=IsolationOptions(call_timeout=2.0))
    # evaluation 20 falls inside the perturbed run (a run takes ~60)
    run = run_verify(request, out=tmp_path)
    assert [r["fault"] for r in run.runs] == [0.0] and run.runs[0]["verdict"] == "s"
    assert run.runs[0]["interface"] == "ModelExchange"
    assert [f["fault"] for f in run.failed] == [1.0, 3.0]
    assert "killed by SIGSEGV" in run.failed[0]["error"] and "time limit of 2 s" in run.failed[1]["error"]
    assert [p.name for p in (tmp_path / "runs").iterdir()] == ["k=4,fault=0.json"]
    with pytest.raises(FmuError, match="verify cannot use Co-Simulation: it runs isolated"):
        run_verify(replace(request, options=replace(options, interface="CoSimulation")))


# ---- one worker per FMU and command (harness.fmi.pool) --------------------------------------------

def test_a_shared_worker_serves_the_next_system_and_a_crashed_one_is_replaced(faulty, private_tmp):
    from harness.fmi import pool

    with pool.shared_workers():
        first = broken(faulty, "segfault")
        np.testing.assert_array_equal(first.f(X0, K), [0.0, -4.0])
        first.close()  # handed back, its FMU closed
        started = pool.started()
        second = broken(faulty, "segfault")
        assert second.pid == first.pid and pool.started() == started  # the same process, a fresh FMU
        for _ in range(FAULT_AT - 2):  # the fault counts from the new FMU's start
            second.f(X0, K)
        with pytest.raises(FmuCrashError, match="killed by SIGSEGV"):
            second.f(X0, K)  # the crash is this system's error ...
        second.close()
        third = broken(faulty, "segfault")  # ... and the next one gets a new worker
        assert third.pid != second.pid and pool.started() == started + 1
        np.testing.assert_array_equal(third.f(X0, K), [0.0, -4.0])
        third.close()
        assert not gone(third.pid)  # idle until the scope ends
    assert gone(third.pid) and list(private_tmp.iterdir()) == []


def test_a_sweep_in_a_shared_scope_records_crashes_and_reuses_the_worker(faulty):
    from harness.fmi import pool

    request = BranchRequest(faulty, "k", 4.0, 5.0, {"fault_at": 3}, points=5,
                            settle=SettleOptions(t_max=0.0), isolation=QUICK)
    with pool.shared_workers():
        started = pool.started()
        sweep = run_sweep(request, "fault", [0.0, FAULTS["segfault"], 0.0, 0.0])
        # one worker for the first branch (reused by the second, which crashed it) and one after
        assert pool.started() - started == 2
    assert [r.branch.fixed["fault"] for r in sweep.runs] == [0.0, 0.0, 0.0]
    assert "killed by SIGSEGV" in sweep.failed[0]["error"]

"""verify's perturbed runs on the Co-Simulation interface (harness.cosim: CVODE inside the FMU)
against TrailingWheel's closed-form characteristic roots and against the same runs on Model
Exchange; FMUs without a usable Co-Simulation interface fall back to Model Exchange, or are
refused when Co-Simulation is demanded."""
from __future__ import annotations

import tempfile
import zipfile
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from harness import verify
from harness.cosim import CoSimulation, classify_cosim, start_problem
from harness.errors import FmiCallError, FmuError, UnknownVariableError
from harness.fmi.archive import check_fmu
from harness.fmi.embedded import embedded_fmu
from harness.fmi.fmu import FmuModel
from harness.fmi.system import FmuSystem
from harness.settle import SettleOptions
from harness.study import PLANS
from harness.study_file import StudyFileError, read_config, write_config
from harness.timedomain import ClassifyOptions
from harness.verify import RunSpec, VerifyOptions, VerifyRequest, run_verify, verify_task

# Newton from the start values (psi = 0.05 rad): a touchdown at an unstable speed would swing
# the wheel round, and Newton would then find it trailing backwards (psi = pi).
OPTIONS = VerifyOptions(output="psi", t_end=3.0, rate_tol=0.01, settle=SettleOptions(t_max=0.0))


@pytest.mark.parametrize("factor, expected", [(0.6, "s"), (1.5, "u"), ("high", "s")])
def test_cosimulation_rate_is_the_least_damped_root(trailing_wheel_fmu, trailing_wheel, factor, expected):
    """As the Model Exchange classify test: the fitted envelope rate of a run from 1e-3 of the
    nominals is the real part of the least damped root of the hand-derived characteristic
    polynomial; the same bound (1 % + 0.005 1/s: peaks sampled every 0.75 ms sit slightly off
    the envelope), on the FMU's own CVODE at rtol 1e-8."""
    low, high = trailing_wheel.critical_speeds()
    V = 1.3 * high if factor == "high" else factor * low
    with FmuModel(trailing_wheel_fmu, start_values={"V": V}) as model:
        system = FmuSystem(model)
        result = classify_cosim(system, np.zeros(3), [], {"V": V}, "psi", ClassifyOptions(t_end=3.0))
    assert result.verdict == expected and result.success
    assert result.calls == {"do_step": 3999} and result.t[-1] == pytest.approx(3.0, rel=1e-12)
    rate = max(trailing_wheel.eigenvalues(V=V).real)
    assert result.rate == pytest.approx(rate, rel=0.01, abs=0.005)


@pytest.mark.parametrize("V", [3.0, 20.0])
def test_verify_runs_on_cosimulation_and_agrees_with_model_exchange(trailing_wheel_fmu, trailing_wheel, V):
    """The same grid point through verify on both interfaces (equilibrium by Newton from the
    start values): the same verdict, and both fitted rates near the closed-form root. Measured
    at 3 m/s: CS -1.1104 (rtol 1e-8; -1.1040 at 1e-10, so the fit itself is good to 0.04 %),
    ME -1.1163 (scipy BDF at rtol 1e-6), closed form -1.1036; at 20 m/s 1.95793, 1.95788,
    1.95819. Allowed: 1 % for CS, 1.5 % for ME."""
    runs = {}
    for interface in ("auto", "ModelExchange"):
        options = replace(OPTIONS, interface=interface)
        runs[interface] = verify_task(RunSpec(trailing_wheel_fmu, {"V": V}, {}, options))
    cs, me = runs["auto"], runs["ModelExchange"]
    assert cs["interface"] == "CoSimulation" and me["interface"] == "ModelExchange"
    assert "fmi2DoStep" in cs["message"] and cs["calls"]["do_step"] == OPTIONS.samples - 1
    assert cs["verdict"] == me["verdict"] == ("s" if V < 4.7 else "u")
    rate = max(trailing_wheel.eigenvalues(V=V).real)
    assert cs["growth_rate"] == pytest.approx(rate, rel=0.01)
    assert me["growth_rate"] == pytest.approx(rate, rel=0.015)


def _without_cosimulation(fmu: Path, folder: Path) -> Path:
    """A copy of the FMU whose model description has no <CoSimulation> element."""
    out = folder / "NoCS.fmu"
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(out, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "modelDescription.xml":
                text = data.decode()
                start = text.index("<CoSimulation")
                data = (text[:start] + text[text.index("/>", start) + 2:]).encode()
            dst.writestr(item, data)
    return out


def test_an_fmu_without_cosimulation_falls_back_or_is_refused(trailing_wheel_fmu, tmp_path):
    fmu = _without_cosimulation(trailing_wheel_fmu, tmp_path)
    assert start_problem(check_fmu(fmu)) == "it has no Co-Simulation interface"
    record = verify_task(RunSpec(fmu, {"V": 3.0}, {}, OPTIONS))
    assert record["interface"] == "ModelExchange" and record["verdict"] == "s"
    request = VerifyRequest(fmu, (("V", (3.0,)), ("c", (5.0,))),
                            options=replace(OPTIONS, interface="CoSimulation"))
    with pytest.raises(FmuError, match="NoCS.fmu: verify cannot use Co-Simulation: it has no Co-Simulation"):
        run_verify(request)


def test_a_state_the_fmu_calculates_blocks_a_cosimulation_start(trailing_wheel_fmu):
    md = check_fmu(trailing_wheel_fmu)
    assert start_problem(md) is None
    md.derivatives[1].variable.derivative.initial = "calculated"
    assert start_problem(md) == ("its state 'psi_dot' has initial='calculated': the FMU calculates "
                                 "it, so a run cannot start from a chosen state")


def test_cosimulation_names_unknown_variables_and_cleans_up(trailing_wheel_fmu):
    with pytest.raises(UnknownVariableError, match="variable 'spedd': no such variable"):
        CoSimulation(trailing_wheel_fmu, {"spedd": 3.0}, ["psi"], 0.01, 1e-8)
    with CoSimulation(trailing_wheel_fmu, {"V": 3.0, "psi": 0.01}, ["psi", "Mz"], 0.01, 1e-8) as run:
        run.advance(0.1)
        assert run.steps == 10 and run.y.shape == (2, 11) and run.y[0, 0] == 0.01
        folder = run._folder
        assert folder.exists()
    assert not folder.exists()


def test_a_study_file_with_an_unknown_interface_names_file_and_key(tmp_path):
    text = write_config(PLANS["TrailingWheel"], embedded_fmu("TrailingWheel"))
    assert 'interface = "auto"' in text
    (tmp_path / "study.toml").write_text(text.replace('interface = "auto"', 'interface = "CS"'))
    with pytest.raises(StudyFileError, match="study.toml: key 'verify': interface must be one of "
                                             "'auto', 'CoSimulation', 'ModelExchange', got 'CS'"):
        read_config(tmp_path / "study.toml")


def test_the_gear_verifies_alike_on_both_interfaces(gear_fmu):
    """The flexible gear (66 states, leaking damper) at V = 35 m/s, Fz = 30 kN, inside its
    shimmy region: both interfaces 'u' with the same fitted rate. Measured 8.700 (CS, CVODE at
    rtol 1e-8) and 8.700 1/s (ME); allowed 1 %."""
    plan = PLANS["NoseGear"].verify
    spec = {"V": 35.0, "Fz": 30000.0}
    runs = [verify_task(RunSpec(gear_fmu, spec, {"damper_scale": 0.03}, replace(plan, interface=i)))
            for i in ("CoSimulation", "ModelExchange")]
    assert [r["interface"] for r in runs] == ["CoSimulation", "ModelExchange"]
    assert runs[0]["verdict"] == runs[1]["verdict"] == "u"
    assert runs[0]["growth_rate"] == pytest.approx(runs[1]["growth_rate"], rel=0.01)


def test_a_failed_cosimulation_run_is_repeated_on_model_exchange(trailing_wheel_fmu, monkeypatch):
    """Under "auto" a CS run that fails (here: fmi2DoStep returning fmi2Error, simulated by
    monkeypatching, since our FMUs do not fail there) is run again on ME, and the run's message
    says why; demanded explicitly, the failure is the run's error instead."""
    def failing(*args, **kwargs):
        raise FmiCallError(trailing_wheel_fmu, "fmi2DoStep", 3, ["CVODE: too much work"])

    monkeypatch.setattr(verify, "classify_cosim", failing)
    record = verify_task(RunSpec(trailing_wheel_fmu, {"V": 3.0}, {}, OPTIONS))
    assert record["interface"] == "ModelExchange" and record["verdict"] == "s"
    assert "Co-Simulation failed (" in record["message"] and "CVODE: too much work" in record["message"]
    demanded = verify_task(RunSpec(trailing_wheel_fmu, {"V": 3.0}, {}, replace(OPTIONS, interface="CoSimulation")))
    assert "fmi2DoStep returned fmi2Error" in demanded["error"]


def test_a_cosimulation_instance_refused_by_the_binary_names_the_fmu(trailing_wheel_fmu, tmp_path, monkeypatch):
    """A model description whose GUID the binary does not know: fmi2Instantiate returns NULL,
    which is an FmiCallError naming the file and the function, and nothing is left extracted."""
    fmu = tmp_path / "WrongGuid.fmu"
    with zipfile.ZipFile(trailing_wheel_fmu) as src, zipfile.ZipFile(fmu, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "modelDescription.xml":
                guid = check_fmu(trailing_wheel_fmu).guid
                data = data.decode().replace(guid, "{00000000-0000-0000-0000-000000000000}").encode()
            dst.writestr(item, data)
    scratch = tmp_path / "scratch"
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))  # where the extraction goes
    with pytest.raises(FmiCallError, match=r"WrongGuid.fmu: fmi2Instantiate returned fmi2Error \(returned NULL"):
        CoSimulation(fmu, {"V": 3.0}, ["psi"], 0.01, 1e-8)
    assert list(scratch.iterdir()) == []

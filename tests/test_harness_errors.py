"""Every kind of bad input gets its own exception, naming the file (and the variable).

Malformed FMUs are built in tmp_path from TrailingWheel.fmu's own model description and
binary, changed in one respect each.
"""
import tempfile
import zipfile

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from harness.errors import (BindingError, FmiCallError, FmuError, FmuFileNotFoundError,
                            NoBinaryError, NonFiniteError, NotAnFmuError, NotModelExchangeError,
                            NotSettableError, SettleError, UnknownVariableError, UnsafeArchiveError,
                            UnsupportedFmiVersionError)
from harness.fmi.fmu import FmuModel, Mode
from harness.fmi.system import FmuSystem, JacobianOptions
from harness.settle import SettleOptions, settle

BINARY = "binaries/linux64/TrailingWheel.so"


@pytest.fixture(autouse=True)
def private_tempdir(tmp_path, monkeypatch):
    """Extraction folders go here, so each test can check that none is left behind."""
    folder = tmp_path / "extract"
    folder.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(folder))
    yield folder
    assert list(folder.iterdir()) == [], "an extraction folder was left behind"


@pytest.fixture(scope="module")
def tw_parts(trailing_wheel_fmu):
    with zipfile.ZipFile(trailing_wheel_fmu) as zf:
        return zf.read("modelDescription.xml").decode(), zf.read(BINARY)


def make_fmu(path, members):
    with zipfile.ZipFile(path, "w") as zf:
        for name, data in members.items():
            zf.writestr(name, data)
    return path


def variant(tmp_path, tw_parts, old="", new="", binary=BINARY, name="variant.fmu"):
    md, so = tw_parts
    assert old in md
    return make_fmu(tmp_path / name, {"modelDescription.xml": md.replace(old, new), binary: so})


def test_missing_file(tmp_path):
    path = tmp_path / "nowhere.fmu"
    with pytest.raises(FmuFileNotFoundError, match="nowhere.fmu: no such file"):
        FmuModel(path)


def test_not_a_zip(tmp_path):
    path = tmp_path / "text.fmu"
    path.write_text("not an archive")
    with pytest.raises(NotAnFmuError, match=r"text\.fmu: not a zip archive"):
        FmuModel(path)


def test_zip_without_model_description(tmp_path):
    path = make_fmu(tmp_path / "empty.fmu", {"readme.txt": "x"})
    with pytest.raises(NotAnFmuError, match="without modelDescription.xml"):
        FmuModel(path)


@pytest.mark.parametrize("member", ["../escaped.txt", "resources/../../escaped.txt", "/tmp/escaped.txt"])
def test_member_escaping_the_extraction_folder(tmp_path, tw_parts, member):
    md, so = tw_parts
    path = make_fmu(tmp_path / "evil.fmu", {"modelDescription.xml": md, BINARY: so, member: "x"})
    with pytest.raises(UnsafeArchiveError, match=r"evil\.fmu: zip member .*escaped\.txt.* outside"):
        FmuModel(path)
    assert not (tmp_path.parent / "escaped.txt").exists()


def test_fmi_1_0_is_refused(tmp_path):
    md = ('<?xml version="1.0" encoding="UTF-8"?>\n<fmiModelDescription fmiVersion="1.0" '
          'modelName="Old" modelIdentifier="Old" guid="{0}" numberOfContinuousStates="0" '
          'numberOfEventIndicators="0"><ModelVariables/></fmiModelDescription>')
    path = make_fmu(tmp_path / "old.fmu", {"modelDescription.xml": md})
    with pytest.raises(UnsupportedFmiVersionError, match=r"old\.fmu: FMI 1\.0 FMU; fmubif supports FMI 2\.0 only"):
        FmuModel(path)


def test_fmi_3_0_vendor_fmu_is_refused(vendor_fmus):
    with pytest.raises(UnsupportedFmiVersionError, match=r"FMU3Model\.fmu: FMI 3\.0 FMU.*FMI 2\.0 only"):
        FmuModel(vendor_fmus["FMU3Model"])


def test_co_simulation_only_is_refused(tmp_path, tw_parts):
    path = variant(tmp_path, tw_parts, "<ModelExchange ", "<CoSimulation ")
    with pytest.raises(NotModelExchangeError, match="Co-Simulation-only FMU"):
        FmuModel(path)


def test_no_binary_for_this_platform(tmp_path, tw_parts):
    path = variant(tmp_path, tw_parts, binary="binaries/win64/TrailingWheel.dll")
    with pytest.raises(NoBinaryError, match=r"binaries/linux64/TrailingWheel\.so is missing "
                                            r"\(platforms present: win64\)"):
        FmuModel(path)


def test_wrong_guid_fails_at_instantiation_and_cleans_up(tmp_path, tw_parts):
    md, _ = tw_parts
    guid = md.split('guid="')[1].split('"')[0]
    path = variant(tmp_path, tw_parts, guid, "{00000000-0000-0000-0000-000000000000}")
    with pytest.raises(FmiCallError, match="fmi2Instantiate returned fmi2Error.*GUID"):
        FmuModel(path)


def test_unknown_variable_suggests_the_closest_names(trailing_wheel_fmu):
    with FmuModel(trailing_wheel_fmu) as model:
        with pytest.raises(UnknownVariableError) as info:
            FmuSystem(model, ["sigmaa"])
        assert "TrailingWheel.fmu: variable 'sigmaa': no such variable" in str(info.value)
        assert info.value.suggestions == ["sigma"]
        with pytest.raises(UnknownVariableError, match="did you mean 'psi_dot'"):
            model.set({"Psi_Dot_": 1.0})
        with pytest.raises(UnknownVariableError, match="'nothing_like_it': no such variable in the "
                                                       "model description$"):
            model.variable("nothing_like_it")


def test_setting_a_constant(tmp_path, tw_parts):
    """A constant added at the end of ModelVariables (indices of ModelStructure unchanged)."""
    constant = ('<ScalarVariable name="g" valueReference="99" causality="local" '
                'variability="constant"><Real start="9.81"/></ScalarVariable>\n  </ModelVariables>')
    path = variant(tmp_path, tw_parts, "</ModelVariables>", constant)
    with FmuModel(path) as model:
        with pytest.raises(NotSettableError, match=r"variant\.fmu: variable 'g': a constant"):
            FmuSystem(model, ["g"])
        with pytest.raises(NotSettableError, match="'g': a constant"):
            model.set({"g": 1.0})
    with pytest.raises(NotSettableError, match="'g': a constant"):
        FmuModel(path, start_values={"g": 1.0})


def test_setting_outputs_and_calculated_parameters(trailing_wheel_fmu, vendor_fmus):
    with FmuModel(trailing_wheel_fmu) as model:
        with pytest.raises(NotSettableError, match="'Mz': causality='output'"):
            FmuSystem(model, ["Mz"])
        with pytest.raises(NotSettableError, match="'der\\(psi\\)'"):
            model.set({"der(psi)": 0.0})
    with pytest.warns(UserWarning), FmuModel(vendor_fmus["Mass_Damper"]) as model:
        with pytest.raises(NotSettableError, match="'damper.flange_b.s': causality='calculatedParameter'"):
            FmuSystem(model, ["damper.flange_b.s"])


def test_bad_bindings(trailing_wheel_fmu, vendor_fmus):
    with FmuModel(trailing_wheel_fmu) as model:
        with pytest.raises(BindingError, match="'V': parameter named more than once"):
            FmuSystem(model, ["V", "c", "V"])
        with pytest.raises(BindingError, match="'VV': binding override .* did you mean 'V'"):
            FmuSystem(model, ["V"], kinds={"VV": "fixed"})
        with pytest.raises(BindingError, match="'V': a tunable cannot be bound as 'state'"):
            FmuSystem(model, ["V"], kinds={"V": "state"})
        with pytest.raises(BindingError, match="'V': unknown binding kind 'slow'"):
            FmuSystem(model, ["V"], kinds={"V": "slow"})
    with pytest.warns(UserWarning), FmuModel(vendor_fmus["Mass_Damper"]) as model:
        with pytest.raises(FmuError, match="Mass_Damper.fmu: .*does not provide directional"):
            FmuSystem(model, [], jacobian=JacobianOptions(method="directional"))


def test_fmi2error_at_initialisation_carries_the_log(trailing_wheel_fmu):
    with pytest.raises(FmiCallError, match=r"fmi2ExitInitializationMode returned fmi2Error; "
                                           r"FMU log: \[logStatusError\] Iz = -1 is outside its range"):
        FmuModel(trailing_wheel_fmu, start_values={"Iz": -1.0})


def test_non_finite_state_is_refused_by_the_fmu(trailing_wheel_fmu):
    """TrailingWheel itself checks its states: fmi2Error with the state's name in the log."""
    with FmuModel(trailing_wheel_fmu) as model:
        with pytest.raises(FmiCallError, match="fmi2SetContinuousStates.*psi is not finite"):
            FmuSystem(model, ["V"]).f(np.array([np.nan, 0.0, 0.0]), [3.0])


def test_nan_derivatives_raise(trailing_wheel_fmu, monkeypatch):
    """What is exercised: FmuSystem's own check of what the FMU returns, on the Python path
    (the compiled loops' check: tests/test_fastcall.py). TrailingWheel never returns non-finite
    derivatives (it answers fmi2Error instead, tested above), so fmi2GetDerivatives is replaced
    by one that returns NaN in der(psi_dot)."""
    with FmuModel(trailing_wheel_fmu) as model:
        system = FmuSystem(model, ["V"], jacobian=JacobianOptions(compiled=False))
        real = model.get_derivatives
        monkeypatch.setattr(model, "get_derivatives", lambda: real() * np.array([1.0, np.nan, 1.0]))
        with pytest.raises(NonFiniteError) as info:
            system.f(np.array([0.01, 0.0, 0.0]), [3.0])
        message = str(info.value)
        assert "TrailingWheel.fmu: variable 'psi_dot': non-finite derivatives" in message
        assert "V=3" in message and "psi=0.01" in message


def test_fmi2fatal_makes_the_instance_unusable(trailing_wheel_fmu, monkeypatch):
    """What is exercised: the harness's handling of status 4. TrailingWheel never returns
    fmi2Fatal, so fmpy's getDerivatives is replaced by one that raises as fmpy does."""
    with FmuModel(trailing_wheel_fmu) as model:
        def fatal(dx, nx):
            raise FMICallException("fmi2GetDerivatives", 4)
        monkeypatch.setattr(model._fmu, "getDerivatives", fatal)
        with pytest.raises(FmiCallError, match="fmi2GetDerivatives returned fmi2Fatal"):
            model.get_derivatives()
        assert model.mode == Mode.FATAL
        with pytest.raises(FmuError, match="unusable"):
            model.get_states()


def test_settle_that_does_not_settle(trailing_wheel_fmu, trailing_wheel):
    V = 10.0
    low, high = trailing_wheel.critical_speeds()
    assert low < V < high  # unstable: the simulation cannot settle
    with FmuModel(trailing_wheel_fmu) as model:
        system = FmuSystem(model, ["V"])
        with pytest.raises(SettleError) as info:
            settle(system, [V], SettleOptions(t_max=1.0, require_settled=True, newton_first=False))
    assert "TrailingWheel.fmu: did not settle by t = 1 s" in str(info.value)
    result = info.value.result
    assert not result.success and not result.settled and result.calls["f"] > 0


def test_settle_newton_failure_is_an_error(trailing_wheel_fmu):
    """No Newton iterations allowed and a start far from the equilibrium: no equilibrium."""
    with FmuModel(trailing_wheel_fmu) as model:
        system = FmuSystem(model, ["V"])
        with pytest.raises(SettleError, match="no equilibrium found: Newton from the start values: "
                           "no convergence in 0.*Newton from the best state seen: no convergence in 0"):
            settle(system, [10.0], SettleOptions(t_max=0.05, max_newton=0))

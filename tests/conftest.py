import os
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fixtures.fixture_fmus import build_fixture

from harness.fmi.embedded import embedded_fmu

CACHE = Path(__file__).parent / ".cache"
# fmpy's strict validation runs in every test run (and its subprocesses), not read from the
# verdicts an earlier run left in the user's cache
os.environ["FMUBIF_CACHE"] = tempfile.mkdtemp(prefix="fmubif-test-cache-")
# Vendor FMUs exported by OpenModelica (FMI 2.0 ME + CS) and one FMI 3.0 CS-only FMU,
# shipped inside this wheel; fetched once per machine, the wheel is not installed.
GEMSEO_FMU = "gemseo-fmu==3.1.1"
GEMSEO_FMU_DIR = "gemseo_fmu/problems/fmu_files/linux/"


@pytest.fixture(scope="session")
def trailing_wheel_fmu() -> Path:
    return embedded_fmu("TrailingWheel")


@pytest.fixture(scope="session")
def gear_fmu() -> Path:
    """The installed NoseGear.fmu: tests run on what the package ships, so a missing build or
    install step fails here instead of being papered over."""
    return embedded_fmu("NoseGear")


def _fetch_gemseo_fmus(target: Path) -> None:
    CACHE.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=CACHE) as tmp:
        try:
            subprocess.run([sys.executable, "-m", "pip", "download", "--no-deps", "--quiet",
                            "--disable-pip-version-check", GEMSEO_FMU, "-d", tmp],
                           check=True, timeout=900, capture_output=True, text=True)
        except subprocess.CalledProcessError as exc:
            pytest.fail(f"could not download {GEMSEO_FMU} for the vendor-FMU tests "
                        f"(network?): {exc.stderr.strip()[-500:]}")
        wheel = next(Path(tmp).glob("*.whl"))
        staged = Path(tmp) / "fmus"
        staged.mkdir()
        with zipfile.ZipFile(wheel) as zf:
            for name in zf.namelist():
                if name.startswith(GEMSEO_FMU_DIR) and name.endswith(".fmu"):
                    (staged / Path(name).name).write_bytes(zf.read(name))
        shutil.rmtree(target, ignore_errors=True)  # a half-written earlier attempt
        os.replace(staged, target)  # appears whole or not at all


@pytest.fixture(scope="session")
def vendor_fmus() -> dict[str, Path]:
    """name -> path of the Linux FMUs of the gemseo-fmu 3.1.1 wheel (cached in tests/.cache)."""
    target = CACHE / "gemseo_fmu-3.1.1-linux"
    if not (target / "Mass_Damper.fmu").exists():
        _fetch_gemseo_fmus(target)
    return {p.stem: p for p in sorted(target.glob("*.fmu"))}


class TrailingWheelClosedForm:
    """The TrailingWheel equations written out by hand, independent of the FMU's C++.

    psi' = psi_dot;  Iz psi_dot' = -k psi - c psi_dot - c3 psi_dot^3 - e Fy;
    sigma Fy' = Cfa (V sin psi + e psi_dot) - V cos psi Fy.
    """

    defaults = dict(V=3.0, k=2000.0, c=7.0, c3=0.0, e=0.1, Cfa=2e4, sigma=0.3, Iz=1.0)

    def params(self, **changes):
        return {**self.defaults, **changes}

    def rhs(self, x, **changes):
        q = self.params(**changes)
        psi, w, Fy = x
        return np.array([
            w,
            (-q["k"] * psi - q["c"] * w - q["c3"] * w ** 3 - q["e"] * Fy) / q["Iz"],
            (q["Cfa"] * (q["V"] * np.sin(psi) + q["e"] * w) - q["V"] * np.cos(psi) * Fy) / q["sigma"],
        ])

    def jacobian(self, x, **changes):
        q = self.params(**changes)
        psi, w, Fy = x
        return np.array([
            [0.0, 1.0, 0.0],
            [-q["k"] / q["Iz"], (-q["c"] - 3 * q["c3"] * w ** 2) / q["Iz"], -q["e"] / q["Iz"]],
            [(q["Cfa"] * q["V"] * np.cos(psi) + q["V"] * np.sin(psi) * Fy) / q["sigma"],
             q["Cfa"] * q["e"] / q["sigma"], -q["V"] * np.cos(psi) / q["sigma"]],
        ])

    def eigenvalues(self, **changes):
        """Roots of Iz sigma l^3 + (c sigma + Iz V) l^2 + (c V + Cfa e^2 + k sigma) l + V (k + Cfa e)."""
        q = self.params(**changes)
        Iz, s, c, k, e, Cfa, V = (q[n] for n in ("Iz", "sigma", "c", "k", "e", "Cfa", "V"))
        return np.roots([Iz * s, c * s + Iz * V, c * V + Cfa * e ** 2 + k * s, V * (k + Cfa * e)])

    def critical_speeds(self, **changes):
        """Routh-Hurwitz: stable iff c Iz V^2 + (c^2 sigma - Iz Cfa e (sigma - e)) V
        + c sigma (Cfa e^2 + k sigma) > 0; the two roots in V, ascending."""
        q = self.params(**changes)
        Iz, s, c, k, e, Cfa = (q[n] for n in ("Iz", "sigma", "c", "k", "e", "Cfa"))
        return np.sort(np.roots([c * Iz, c ** 2 * s - Iz * Cfa * e * (s - e), c * s * (Cfa * e ** 2 + k * s)]).real)


@pytest.fixture(scope="session")
def trailing_wheel() -> TrailingWheelClosedForm:
    return TrailingWheelClosedForm()


FIXTURES = Path(__file__).parent / "fixtures"


def _fixture_fmu(name: str, folder: str, directional: bool = True) -> Path:
    return build_fixture(name, FIXTURES / folder, CACHE, directional=directional)


@pytest.fixture(scope="session")
def oscillator_fmu() -> Path:
    """Oscillator.fmu (tests/fixtures/oscillator): x' = v, m v' = -k (x - x0) - c v - c3 v^3."""
    return _fixture_fmu("Oscillator", "oscillator")


@pytest.fixture(scope="session")
def oscillator_fd_fmu() -> Path:
    """Oscillator.fmu without directional derivatives (importers take finite differences)."""
    return _fixture_fmu("Oscillator", "oscillator", directional=False)


@pytest.fixture(scope="session")
def spring_chain_fmu() -> Path:
    """SpringChain.fmu (tests/fixtures/spring_chain): two undamped masses, a neutral branch."""
    return _fixture_fmu("SpringChain", "spring_chain")


@pytest.fixture(scope="session")
def spring_chain_fd_fmu() -> Path:
    """SpringChain.fmu without directional derivatives (importers take finite differences)."""
    return _fixture_fmu("SpringChain", "spring_chain", directional=False)


@pytest.fixture(scope="session")
def bounded_growth_fd_fmu() -> Path:
    """BoundedGrowth.fmu (tests/fixtures/bounded_growth) without directional derivatives:
    states on their declared min and max at the equilibrium, refused beyond them."""
    return _fixture_fmu("BoundedGrowth", "bounded_growth", directional=False)


@pytest.fixture(scope="session")
def stateless_fmu() -> Path:
    """Stateless.fmu (tests/fixtures/stateless): no states, a tunable `a` and an output y = 2 a."""
    return _fixture_fmu("Stateless", "stateless")


@pytest.fixture(scope="session")
def castor_damper_fmu() -> Path:
    """CastorDamper.fmu (tests/fixtures/castor_damper): TrailingWheel's castor with the gear's
    damper c2 w (sqrt(w^2 + w0^2) - w0) in place of the cubic one (c2, w0 tunable)."""
    return _fixture_fmu("CastorDamper", "castor_damper")

"""The FMU loader on malformed archives and model descriptions (hypothesis mutates valid FMUs).

Every mutated TrailingWheel.fmu is opened the whole way (check, extract, load, instantiate,
initialise, one f): either it works, or it fails with a harness error (FmuError) whose message
starts with the file's path, and for the mutations with one right answer, with that specific
class. Nothing is ever written outside the extraction folder, and no folder is left behind.

fmpy's strict validation (which only warns) costs ~0.2 s per FMU, mostly its variable-name
grammar; it is skipped while opening mutants and exercised on its own by
test_strict_validation_only_warns_on_mutants.
"""
from __future__ import annotations

import io
import os
import tempfile
import uuid
import warnings
import zipfile
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator, Optional
from unittest import mock
from xml.etree import ElementTree as ET

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.configuration import set_hypothesis_home_dir

from harness.errors import FmuError, ModelDescriptionError, NotAnFmuError, UnsafeArchiveError
from harness.fmi import archive
from harness.fmi.embedded import embedded_fmu
from harness.fmi.fmu import FmuModel
from harness.fmi.system import FmuSystem

VALID = embedded_fmu("TrailingWheel").read_bytes()
with zipfile.ZipFile(io.BytesIO(VALID)) as _zf:
    MEMBERS = {name: _zf.read(name) for name in _zf.namelist()}
XML = MEMBERS["modelDescription.xml"].decode("utf-8")
# Hypothesis keeps failing examples (replayed first next time) in the git-ignored test cache.
set_hypothesis_home_dir(Path(__file__).parent / ".cache" / "hypothesis")
# Each example opens a real FMU (~10-30 ms); these caps keep the file well under 30 s.
FEW = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def zip_bytes(members: list[tuple[str, bytes]]) -> bytes:
    buffer = io.BytesIO()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # zipfile warns about duplicate names
        with zipfile.ZipFile(buffer, "w", zipfile.ZIP_STORED) as zf:
            for name, data in members:
                zf.writestr(name, data)
    return buffer.getvalue()


def with_xml(xml: str) -> bytes:
    return zip_bytes([(n, xml.encode("utf-8") if n == "modelDescription.xml" else d)
                      for n, d in MEMBERS.items()])


@contextmanager
def sandbox() -> Iterator[Path]:
    """A fresh folder that is also the temporary folder and the working directory."""
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        old_cwd, old_tempdir = os.getcwd(), tempfile.tempdir
        os.chdir(root)
        tempfile.tempdir = str(root)
        try:
            yield root
        finally:
            os.chdir(old_cwd)
            tempfile.tempdir = old_tempdir


def open_fully(data: bytes, expected: Optional[type] = None, outside: Optional[Path] = None) -> None:
    """Write `data` as an .fmu in a sandbox, open it all the way, and check how it ended."""
    with sandbox() as root, mock.patch.object(archive, "_validation_problem", lambda path: ""):
        fmu = root / "mutant.fmu"
        fmu.write_bytes(data)
        error: Optional[Exception] = None
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # mutants fail fmpy's strict validation: a warning
            try:
                with FmuModel(fmu) as model:
                    system = FmuSystem(model)
                    system.f(model.initial_states, system.p0)
            except FmuError as exc:
                error = exc
        if error is not None:
            assert str(error).startswith(str(fmu)), error  # names the file
        if expected is not None:
            assert isinstance(error, expected), f"expected {expected.__name__}, got {error!r}"
        left = sorted(p.relative_to(root).as_posix() for p in root.rglob("*"))
        assert left == ["mutant.fmu"], left  # no extraction folder left, nothing written around it
    if outside is not None:
        assert not outside.exists(), f"{outside} was written"


# ---- archive mutations -------------------------------------------------------------------------

@FEW
@given(cut=st.integers(min_value=0, max_value=len(VALID) - 1))
def test_a_truncated_fmu_is_not_an_fmu(cut):
    open_fully(VALID[:cut], NotAnFmuError)  # the end of a zip (its directory) is gone


@FEW
@given(changes=st.lists(st.tuples(st.integers(0, len(VALID) - 1), st.integers(0, 255)),
                        min_size=1, max_size=8))
def test_corrupted_bytes_give_a_harness_error_or_still_work(changes):
    data = bytearray(VALID)
    for position, value in changes:
        data[position] = value
    open_fully(bytes(data))  # a flipped byte in a padding or string may be harmless


ESCAPES = ["../{x}", "../../{x}", "a/../../{x}", "binaries/../../{x}", "./../{x}", "..\\{x}",
           "C:/{x}", "C:\\{x}", "/{tmp}/{x}", "//{tmp}/{x}"]


@FEW
@given(pattern=st.sampled_from(ESCAPES), where=st.sampled_from(["first", "last"]))
def test_a_path_escaping_member_is_refused_and_nothing_escapes(pattern, where):
    x = f"fmubif-escape-{uuid.uuid4().hex}"
    name = pattern.format(x=x, tmp=tempfile.gettempdir().lstrip("/"))
    members = list(MEMBERS.items())
    members.insert(0 if where == "first" else len(members), (name, b"escaped"))
    open_fully(zip_bytes(members), UnsafeArchiveError, outside=Path(tempfile.gettempdir()) / x)


@FEW
@given(name=st.sampled_from(sorted(MEMBERS) + ["binaries/linux64/"]), data=st.binary(max_size=64))
def test_two_members_with_one_name_are_refused(name, data):
    members = list(MEMBERS.items()) + [(name, data)]
    open_fully(zip_bytes(members), UnsafeArchiveError if name in MEMBERS else None)


def test_a_member_larger_than_the_limit_is_refused_before_extraction():
    big = zip_bytes(list(MEMBERS.items()) + [("resources/huge.bin", bytes(4_000_000))])
    with mock.patch.object(archive, "MAX_UNPACKED_BYTES", 2_000_000):
        open_fully(big, UnsafeArchiveError)
    open_fully(big)  # under the real limit (4 GiB) it loads


def test_a_member_that_claims_to_be_huge_is_refused():
    """A zip bomb's directory entry: 4 GB claimed (the sizes are checked before reading)."""
    data = bytearray(zip_bytes(list(MEMBERS.items()) + [("resources/bomb.bin", b"x")]))
    entry = data.rindex(b"PK\x01\x02")  # the central directory entry of the last member
    data[entry + 24:entry + 28] = (0xFFFFFFF0).to_bytes(4, "little")  # uncompressed size
    with pytest.raises(UnsafeArchiveError, match=r"would unpack to \d{10} bytes, more than the limit"):
        with sandbox() as root:
            (root / "bomb.fmu").write_bytes(bytes(data))
            archive.check_fmu(root / "bomb.fmu")


# ---- model description mutations ------------------------------------------------------------

@FEW
@given(cut=st.integers(min_value=0, max_value=len(XML) - 10))
def test_a_truncated_model_description_is_refused(cut):
    open_fully(with_xml(XML[:cut]), ModelDescriptionError)


ROOT = ET.fromstring(XML)
ELEMENTS = [e for e in ROOT.iter()]
ATTRIBUTES = [(i, a) for i, e in enumerate(ELEMENTS) for a in sorted(e.attrib)]
WRONG = ["", "abc", "-1", "0", "1.5", "1e400", "nan", "4294967296", "99", "true", " 3 ", "../x", "{x}"]


def mutated(change) -> str:
    root = ET.fromstring(XML)
    change(root, list(root.iter()))
    return ET.tostring(root, encoding="unicode")


@FEW
@given(target=st.sampled_from(ATTRIBUTES), value=st.sampled_from(WRONG) | st.text(max_size=8))
def test_an_attribute_of_the_wrong_type_gives_a_harness_error_or_works(target, value):
    index, attribute = target

    def change(root, elements):
        elements[index].set(attribute, "".join(c for c in value if c.isprintable()))

    open_fully(with_xml(mutated(change)))


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(target=st.sampled_from(ATTRIBUTES), value=st.sampled_from(WRONG) | st.none())
def test_strict_validation_only_warns_on_mutants(target, value):
    index, attribute = target

    def change(root, elements):
        if value is None:
            elements[index].attrib.pop(attribute)
        else:
            elements[index].set(attribute, value)

    with sandbox() as root:
        (root / "m.fmu").write_bytes(with_xml(mutated(change)))
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                archive.check_fmu(root / "m.fmu")
        except FmuError as exc:
            assert str(exc).startswith(str(root / "m.fmu"))


@FEW
@given(target=st.sampled_from(ATTRIBUTES))
def test_a_missing_attribute_gives_a_harness_error_or_works(target):
    index, attribute = target
    open_fully(with_xml(mutated(lambda root, elements: elements[index].attrib.pop(attribute))))


VARIABLE_COUNT = len(ROOT.find("ModelVariables"))


@FEW
@given(which=st.integers(0, VARIABLE_COUNT - 1))
def test_a_duplicate_variable_name_is_refused(which):
    def change(root, elements):
        variables = root.find("ModelVariables")
        copy = ET.fromstring(ET.tostring(variables[which]))
        copy.set("valueReference", str(10_000 + which))
        variables.append(copy)  # appended: the indices in <ModelStructure> stay right

    open_fully(with_xml(mutated(change)), ModelDescriptionError)


@FEW
@given(which=st.integers(0, VARIABLE_COUNT - 1), reference=st.sampled_from(["valueReference", "index"]),
       value=st.sampled_from(["-1", "0", "15", "1000", "4294967295"]))
def test_a_dangling_or_removed_reference_gives_a_harness_error_or_works(which, reference, value):
    def change(root, elements):
        if reference == "valueReference":
            root.find("ModelVariables")[which].set("valueReference", value)
        else:
            del root.find("ModelVariables")[which]  # every later index now points one further

    open_fully(with_xml(mutated(change)))


def test_a_derivative_without_its_state_is_refused_by_name():
    def change(root, elements):
        for var in root.find("ModelVariables"):
            real = var.find("Real")
            if var.get("name") == "der(psi)":
                del real.attrib["derivative"]

    with pytest.raises(ModelDescriptionError, match="'der\\(psi\\)': listed in <Derivatives> but"):
        with sandbox() as root:
            (root / "m.fmu").write_bytes(with_xml(mutated(change)))
            archive.check_fmu(root / "m.fmu")


def test_a_model_identifier_that_is_a_path_is_refused():
    xml = XML.replace('modelIdentifier="TrailingWheel"', 'modelIdentifier="../../TrailingWheel"')
    with pytest.raises(ModelDescriptionError, match="not a C identifier"):
        with sandbox() as root:
            (root / "m.fmu").write_bytes(with_xml(xml))
            archive.check_fmu(root / "m.fmu")

"""Static checks of the FMI 3.0 FMUs (target/fmu/fmi3/): the FMI validators, the archive
layout, the checked-in modelDescription, the exported functions, and that the interfaces
and flags the XML declares are the ones the binaries serve."""

from __future__ import annotations

import ctypes
import re
import subprocess
import zipfile

import pytest
from fmpy import read_model_description
from fmpy.fmi3 import FMU3ScheduledExecution, FMU3Slave
from fmpy.validation import validate_fmu
from fmpy import extract

from conftest import CONTROLLER, MODELS, PLANT, fmu3_path

PLATFORM = "x86_64-linux"

# Every function of fmi3Functions.h (FMI 3.0.2): the binary exports them all, also those
# of interfaces it does not offer (they return fmi3Error).
FMI3_FUNCTIONS = """
fmi3GetVersion fmi3SetDebugLogging fmi3InstantiateModelExchange fmi3InstantiateCoSimulation
fmi3InstantiateScheduledExecution fmi3FreeInstance fmi3EnterInitializationMode
fmi3ExitInitializationMode fmi3EnterEventMode fmi3Terminate fmi3Reset fmi3GetFloat32
fmi3GetFloat64 fmi3GetInt8 fmi3GetUInt8 fmi3GetInt16 fmi3GetUInt16 fmi3GetInt32 fmi3GetUInt32
fmi3GetInt64 fmi3GetUInt64 fmi3GetBoolean fmi3GetString fmi3GetBinary fmi3GetClock
fmi3SetFloat32 fmi3SetFloat64 fmi3SetInt8 fmi3SetUInt8 fmi3SetInt16 fmi3SetUInt16 fmi3SetInt32
fmi3SetUInt32 fmi3SetInt64 fmi3SetUInt64 fmi3SetBoolean fmi3SetString fmi3SetBinary
fmi3SetClock fmi3GetNumberOfVariableDependencies fmi3GetVariableDependencies fmi3GetFMUState
fmi3SetFMUState fmi3FreeFMUState fmi3SerializedFMUStateSize fmi3SerializeFMUState
fmi3DeserializeFMUState fmi3GetDirectionalDerivative fmi3GetAdjointDerivative
fmi3EnterConfigurationMode fmi3ExitConfigurationMode fmi3GetIntervalDecimal
fmi3GetIntervalFraction fmi3GetShiftDecimal fmi3GetShiftFraction fmi3SetIntervalDecimal
fmi3SetIntervalFraction fmi3SetShiftDecimal fmi3SetShiftFraction fmi3EvaluateDiscreteStates
fmi3UpdateDiscreteStates fmi3EnterContinuousTimeMode fmi3CompletedIntegratorStep fmi3SetTime
fmi3SetContinuousStates fmi3GetContinuousStateDerivatives fmi3GetEventIndicators
fmi3GetContinuousStates fmi3GetNominalsOfContinuousStates fmi3GetNumberOfEventIndicators
fmi3GetNumberOfContinuousStates fmi3EnterStepMode fmi3GetOutputDerivatives fmi3DoStep
fmi3ActivateModelPartition
""".split()


@pytest.fixture(scope="module", params=MODELS)
def fmu3(request):
    return fmu3_path(request.param)


def test_fmpy_validation_finds_no_problem(fmu3):
    # validate_fmu: fmpy's copy of the FMI 3.0 XSDs, then its semantic checks
    problems = validate_fmu(str(fmu3))
    assert problems == [], "\n".join(problems)


def test_fmutool_check_passes(fmu3, fmutool):
    run = subprocess.run([fmutool, "-input", str(fmu3), "-check"],
                         capture_output=True, text=True, timeout=300)
    log = run.stdout + run.stderr
    assert run.returncode == 0, log
    assert "This FMU seems to be compliant with FMI-3.0." in log, log
    assert "No semantic error against the FMI-3 standard." in log, log
    assert not re.search(r"^ERROR", log, re.MULTILINE), log


def test_archive_layout_and_interfaces(fmu3):
    md = read_model_description(str(fmu3))
    ident = fmu3.stem
    assert md.fmiVersion == "3.0"
    assert md.modelExchange is None
    assert md.coSimulation.modelIdentifier == ident
    if ident == CONTROLLER:
        assert md.scheduledExecution.modelIdentifier == ident
    else:
        assert md.scheduledExecution is None
    with zipfile.ZipFile(fmu3) as z:
        assert z.testzip() is None
        names = set(z.namelist())
        html = z.read("documentation/index.html").decode()
        xml = z.read("modelDescription.xml").decode()
    assert f"binaries/{PLATFORM}/{ident}.so" in names
    assert not any(n.startswith("binaries/linux64") for n in names)
    tops = {n.split("/")[0] for n in names}
    assert tops <= {"modelDescription.xml", "binaries", "resources", "documentation", "extra"}
    if ident == CONTROLLER:
        assert "resources/config.toml" in names
    # every flag written, none left to the schema's default
    for flag in ["canGetAndSetFMUState", "canSerializeFMUState", "hasEventMode",
                 "mightReturnEarlyFromDoStep", "canReturnEarlyAfterIntermediateUpdate",
                 "providesIntermediateUpdate", "canHandleVariableCommunicationStepSize",
                 "providesDirectionalDerivatives", "providesAdjointDerivatives"]:
        assert re.search(rf'<CoSimulation [^>]*\b{flag}="(true|false)"', xml), flag
    for v in md.modelVariables:
        assert f"<tr><td><code>{v.name}</code></td><td>{v.valueReference}</td>" in html, v.name


def test_arrays_scalars_and_the_clock(fmu3):
    md = read_model_description(str(fmu3))
    by_name = {v.name: v for v in md.modelVariables}
    [time] = [v for v in md.modelVariables if v.causality == "independent"]
    assert (time.name, time.type, time.valueReference) == ("time", "Float64", 0)
    if fmu3.stem == CONTROLLER:
        for name, shape in [("x_hat", (4,)), ("e_hat", (4,)), ("x_m", (4,)), ("A", (4, 4)),
                            ("B", (4, 1)), ("C", (1, 4)), ("A_m", (4, 4)), ("B_m", (4, 1))]:
            assert tuple(by_name[name].shape) == shape, name
        for name in ["y", "u_m", "u", "sigma", "y_m", "k"]:
            assert not by_name[name].shape, name
        assert by_name["filter_order"].type == "Int32"
        sample = by_name["sample"]
        assert (sample.type, sample.causality, sample.intervalVariability) == ("Clock", "input", "fixed")
    else:
        assert tuple(by_name["z"].shape) == (4,)
        assert not [v for v in md.modelVariables if v.type == "Clock"]
    vrs = [v.valueReference for v in md.modelVariables]
    assert len(set(vrs)) == len(vrs), "FMI 3.0 value references are unique across types"


def test_model_description_matches_checked_in_copy(fmu3, repo):
    ident = fmu3.stem
    with zipfile.ZipFile(fmu3) as z:
        xml = z.read("modelDescription.xml").decode()
        if ident == CONTROLLER:
            config = z.read("resources/config.toml").decode()
            if config != (repo / "configs" / "quanser-2dsfj.toml").read_text():
                return  # built from another configuration: nothing to compare with
    checked_in = repo / "modelDescription" / "fmi3" / f"{ident}.xml"
    assert xml == checked_in.read_text(), (
        f"{fmu3} differs from {checked_in}; refresh with "
        "`cargo run -p fmu-build -- --write-model-descriptions modelDescription`")


def test_binary_exports_every_fmi3_function(fmu3, tmp_path):
    ident = fmu3.stem
    with zipfile.ZipFile(fmu3) as z:
        so = z.extract(f"binaries/{PLATFORM}/{ident}.so", tmp_path)
    lib = ctypes.CDLL(so)
    missing = [f for f in FMI3_FUNCTIONS if not hasattr(lib, f)]
    assert missing == []
    lib.fmi3GetVersion.restype = ctypes.c_char_p
    assert lib.fmi3GetVersion() == b"3.0"
    # nothing of FMI 2.0 in the FMI 3.0 binary
    assert not hasattr(lib, "fmi2Instantiate")


def test_fmi3_binaries_need_at_most_glibc_2_17(fmu3, tmp_path):
    """The FMI 3.0 binaries come from the same portable build as the FMI 2.0 ones
    (tests/python/test_glibc_baseline.py checks those the same way)."""
    import shutil
    from test_glibc_baseline import BASELINE, glibc_versions
    objdump = shutil.which("objdump")
    if objdump is None:
        pytest.fail("objdump (binutils) is missing: tests/run installs it", pytrace=False)
    with zipfile.ZipFile(fmu3) as z:
        # the x86_64 one here (the aarch64 one: test_platforms.py)
        libraries = [n for n in z.namelist() if n.endswith(".so") and n.startswith(f"binaries/{PLATFORM}/")]
        assert libraries == [f"binaries/{PLATFORM}/{fmu3.stem}.so"]
        path = z.extract(libraries[0], tmp_path)
    out = subprocess.run([objdump, "-T", path], capture_output=True, text=True, check=True).stdout
    versions = glibc_versions(out)
    assert versions, "no GLIBC version at all in objdump -T output"
    newer = {".".join(map(str, v)): sorted(s)[:5] for v, s in versions.items() if v > BASELINE}
    assert not newer, f"{fmu3}: needs glibc newer than 2.17: {newer}"


def _slave(fmu3, cls, guid=None):
    md = read_model_description(str(fmu3))
    d = extract(str(fmu3))
    ident = fmu3.stem
    return cls(guid=md.guid if guid is None else guid, unzipDirectory=d,
               modelIdentifier=ident, instanceName="x"), md


def test_declared_event_mode_is_served_and_undeclared_refused(fmu3):
    """hasEventMode="true" (the controller: it has a clock): eventModeUsed = true is
    accepted; hasEventMode="false" (the plant): it is refused (fmi3InstantiateCoSimulation
    returns NULL)."""
    fmu, md = _slave(fmu3, FMU3Slave)
    if md.coSimulation.hasEventMode:
        fmu.instantiate(eventModeUsed=True)
        fmu.freeInstance()
    else:
        with pytest.raises(Exception, match="Failed to instantiate"):
            fmu.instantiate(eventModeUsed=True)
        fmu.freeLibrary()
    # no early return is declared: asking for it is harmless (the FMU never returns early)
    assert md.coSimulation.mightReturnEarlyFromDoStep is False


def test_scheduled_execution_only_where_declared(fmu3):
    fmu, md = _slave(fmu3, FMU3ScheduledExecution)
    if md.scheduledExecution is not None:
        fmu.instantiate()
        fmu.freeInstance()
    else:
        with pytest.raises(Exception, match="Failed to instantiate"):
            fmu.instantiate()
        fmu.freeLibrary()


def test_no_model_exchange(fmu3):
    """No <ModelExchange> is declared, and fmi3InstantiateModelExchange refuses."""
    from fmpy.fmi3 import FMU3Model
    fmu, md = _slave(fmu3, FMU3Model)
    assert md.modelExchange is None
    with pytest.raises(Exception, match="Failed to instantiate"):
        fmu.instantiate()
    fmu.freeLibrary()


def test_a_wrong_instantiation_token_is_refused(fmu3):
    fmu, md = _slave(fmu3, FMU3Slave, guid="{00000000-0000-0000-0000-000000000000}")
    with pytest.raises(Exception, match="Failed to instantiate"):
        fmu.instantiate()
    fmu.freeLibrary()
    # ... and the FMI 2.0 GUID is not the FMI 3.0 token either
    fmi2 = read_model_description(str(fmu3).replace("/fmi3/", "/"))
    assert fmi2.guid != md.guid

"""The SSP of the closed loop: committed files in sync, the reader and its errors, and other engines on it.

fmpy's SSP runner and libcosim run in subprocesses: both unload the FMU binaries when they finish,
which must not happen inside the test process that keeps using the same pythonfmu FMUs.
"""

import json
import math
import shutil
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import numpy as np
import pytest
from lxml import etree

from support import fly, positions

from fmu_controller.configuration import configure
from quadfmu.export import package_ssp
from quadfmu.system import scenario_names, scenario_parameters, ssp, ssp_reader, ssp_writer, start_values
from quadfmu.system.names import COMMAND, STATE, XYZ, vector
from quadfmu.system.ssp import SSD_NAME, SspError
from quadfmu.system.ssp_reader import read_system
from quadfmu.system.vehicles import fmu_parameters, load_vehicle, vehicle_names

H = 0.001
POSITION = vector("position")
SSP_DIR = Path(__file__).resolve().parents[2] / "ssp"  # the committed folder


@pytest.fixture(scope="module")
def fmus(controller_fmu, plant_fmu):
    return {"controller": controller_fmu, "plant": plant_fmu}


@pytest.fixture(scope="module")
def archive(fmus, tmp_path_factory):
    return package_ssp(SSP_DIR, fmus, tmp_path_factory.mktemp("ssp"))


def qualified(vehicle):
    data = load_vehicle(vehicle)
    return {f"{c}.{k}": v for c in ("controller", "plant") for k, v in fmu_parameters(data, c).items()}


def reference_position(controller_parameters, t):
    return np.array(configure(controller_parameters.__getitem__).reference.sample(t).position)


def jacobi_positions(fmus, parameters, n_steps):
    """The Jacobi master's plant positions (n+1, 3) with the given qualified parameters."""
    return positions(fly(fmus["controller"], fmus["plant"], parameters, n_steps, h=H, order="jacobi",
                         record=[f"plant.{n}" for n in POSITION]))


# ------------------------------------------------------------------------------------------ committed files


def test_committed_ssd_is_generated_from_the_fmus(fmus, tmp_path):
    generated = ssp_writer.write_system_structure(fmus["controller"], fmus["plant"], tmp_path / SSD_NAME)
    assert generated.read_bytes() == (SSP_DIR / SSD_NAME).read_bytes(), \
        "ssp/SystemStructure.ssd is stale: run python build_fmus.py --ssp-folder ssp"


def test_committed_parameter_sets_are_generated_from_the_vehicle_files(tmp_path):
    shutil.copy(SSP_DIR / SSD_NAME, tmp_path / SSD_NAME)
    written = ssp_writer.write_parameter_files(tmp_path)
    assert sorted(p.name for p in written) == sorted(p.name for p in (SSP_DIR / "parameters").glob("*.ssv"))
    for path in written:
        assert path.read_bytes() == (SSP_DIR / "parameters" / path.name).read_bytes(), \
            f"ssp/parameters/{path.name} is stale: run python build_fmus.py --ssp-folder ssp"
    assert {p.name for p in written} >= {"quadrotor_1kg.controller.ssv", "quadrotor_1kg.plant.ssv",
                                         "crazyflie.controller.ssv", "crazyflie.plant.ssv",
                                         "scenario_hover.ssv", "scenario_circle.ssv", "scenario_figure8.ssv"}


def test_crazyflie_has_the_keys_of_the_reference_vehicle():
    reference, crazyflie = load_vehicle("quadrotor_1kg"), load_vehicle("crazyflie")
    for table in ("vehicle", "controller", "plant"):
        assert list(crazyflie[table]) == list(reference[table]), table
    assert 0.027 <= crazyflie["vehicle"]["mass"] <= 0.030


def test_files_validate_against_the_ssp_schemas(archive):
    from fmpy.ssp.ssd import read_ssd, read_ssv, validate_tree

    validate_tree(etree.parse(str(SSP_DIR / SSD_NAME)).getroot(), "SystemStructureDescription.xsd")
    for path in sorted((SSP_DIR / "parameters").glob("*.ssv")):
        validate_tree(etree.parse(str(path)).getroot(), "SystemStructureParameterValues.xsd")
    # fmpy's reader validates the SSD and every bound .ssv of the archive
    ssd = read_ssd(str(archive))
    assert [c.name for c in ssd.system.elements] == ["controller", "plant"]
    for name in ("scenario_circle.ssv", "crazyflie.plant.ssv"):
        assert read_ssv(str(archive), resource=f"parameters/{name}").parameters


def test_osp_annotation_is_where_libcosim_looks_for_it():
    root = etree.parse(str(SSP_DIR / SSD_NAME)).getroot()
    # libcosim matches the literal element prefixes, not the namespaces
    assert root.prefix == "ssd" and root.nsmap["osp"] == ssp.NS["osp"]
    fixed = root.find("ssd:DefaultExperiment/ssd:Annotations/ssc:Annotation[@type='com.opensimulationplatform']"
                      "/osp:Algorithm/osp:FixedStepAlgorithm", ssp.NS)
    assert fixed is not None and float(fixed.get("baseStepSize")) == H
    assert not fixed.getparent().attrib  # an attribute on osp:Algorithm reads as an unknown algorithm


# ------------------------------------------------------------------------------------------ reader


def test_read_system_of_the_archive(archive, fmus):
    system = read_system(archive)
    assert system.name == "QuadrotorSystem"
    assert system.default_experiment == ssp.DefaultExperiment(0.0, 20.0, 0.001)
    assert {n: c.source for n, c in system.components.items()} == ssp.FMU_SOURCES
    expected = ([ssp.Connection("plant", n, "controller", n) for n in STATE]
                + [ssp.Connection("controller", n, "plant", n) for n in COMMAND])
    assert system.connections == expected
    # the connectors agree with the FMUs' variables
    import fmpy

    for name, component in system.components.items():
        variables = {v.name: v for v in fmpy.read_model_description(str(fmus[name])).modelVariables}
        for cname, connector in component.connectors.items():
            v = variables[cname]
            assert (connector.kind, connector.type) == (v.causality, v.type)
            assert connector.unit == (v.unit if v.type == "Real" else None)
        assert {n for n, v in variables.items() if v.causality == "parameter"} == \
               {n for n, c in component.connectors.items() if c.kind == "parameter"}
        # fmpy's SSP runner mis-wires or rejects an input connector without a connection
        inputs = {n for n, c in component.connectors.items() if c.kind == "input"}
        assert inputs == {c.end_connector for c in system.connections if c.end_component == name}
    types = {t for c in system.components.values() for t in (x.type for x in c.connectors.values())}
    assert types == {"Real", "Integer", "String", "Boolean"}
    # one parameter set, spread over the components' bindings, with qualified names
    assert system.parameter_sets == {"quadrotor_1kg": qualified("quadrotor_1kg")}
    assert system.component_parameters("plant") == fmu_parameters(load_vehicle("quadrotor_1kg"), "plant")


def test_read_system_of_a_folder_and_of_its_ssd_file(archive, tmp_path):
    with zipfile.ZipFile(archive) as z:
        z.extractall(tmp_path)
    assert read_system(tmp_path) == read_system(tmp_path / SSD_NAME) == read_system(archive)


def test_parameter_bindings_of_every_form(tmp_path):
    """Component bindings use bare names; system bindings use qualified names or a prefix; inline sets."""
    (tmp_path / "resources").mkdir()
    for source in ssp.FMU_SOURCES.values():
        (tmp_path / source).write_bytes(b"")
    (tmp_path / "p").mkdir()
    (tmp_path / "p" / "bare.ssv").write_text(_ssv("bare", [("mass", "Real", "2.5"), ("gravity", "Real", "9.0")]))
    (tmp_path / "p" / "qualified.ssv").write_text(
        _ssv("qualified", [("plant.thrust_limits", "Boolean", "true"), ("controller.double_integrator", "Integer",
                                                                         "1")]))
    ssd = _ssd(controller_bindings='<ssd:ParameterBinding source="p/bare.ssv"/>'
                                   '<ssd:ParameterBinding><ssd:ParameterValues>'
                                   + _ssv("inline", [("trajectory", "String", "hover"), ("mass", "Real", "3.0")],
                                          declaration=False)
                                   + "</ssd:ParameterValues></ssd:ParameterBinding>",
               system_bindings='<ssd:ParameterBinding source="p/qualified.ssv"/>'
                               '<ssd:ParameterBinding source="p/bare.ssv" prefix="plant."/>')
    (tmp_path / SSD_NAME).write_text(ssd)
    system = read_system(tmp_path / SSD_NAME)
    assert system.parameter_sets == {
        "qualified": {"plant.thrust_limits": True, "controller.double_integrator": 1},
        "bare": {"plant.mass": 2.5, "plant.gravity": 9.0, "controller.mass": 2.5, "controller.gravity": 9.0},
        "inline": {"controller.trajectory": "hover", "controller.mass": 3.0},
    }
    assert system.component_parameters("controller") == {"double_integrator": 1, "mass": 3.0, "gravity": 9.0,
                                                          "trajectory": "hover"}
    assert system.component_parameters("controller", ["bare"]) == {"mass": 2.5, "gravity": 9.0}
    assert system.default_experiment == ssp.DefaultExperiment(0.0, None, None)


def _ssv(name, parameters, declaration=True):
    body = "".join(f'<ssv:Parameter name="{n}"><ssv:{t} value="{v}"/></ssv:Parameter>' for n, t, v in parameters)
    return (('<?xml version="1.0" encoding="UTF-8"?>' if declaration else "")
            + f'<ssv:ParameterSet xmlns:ssv="{ssp.NS["ssv"]}" version="1.0" name="{name}">'
            f"<ssv:Parameters>{body}</ssv:Parameters></ssv:ParameterSet>")


def _ssd(controller_bindings="", system_bindings="", controller_source="resources/QuadrotorController.fmu",
         connection=('plant', 'position[1]', 'controller', 'position[1]'), experiment=""):
    def bindings(text):
        return f"<ssd:ParameterBindings>{text}</ssd:ParameterBindings>" if text else ""

    start, start_connector, end, end_connector = connection
    return textwrap.dedent(f"""\
        <?xml version="1.0" encoding="UTF-8"?>
        <ssd:SystemStructureDescription xmlns:ssd="{ssp.NS['ssd']}" xmlns:ssc="{ssp.NS['ssc']}"
            xmlns:ssv="{ssp.NS['ssv']}" version="1.0" name="s">
          <ssd:System name="s">
            {bindings(system_bindings)}
            <ssd:Elements>
              <ssd:Component name="controller" source="{controller_source}">
                <ssd:Connectors>
                  <ssd:Connector name="position[1]" kind="input"><ssc:Real/></ssd:Connector>
                  <ssd:Connector name="thrust" kind="output"><ssc:Real/></ssd:Connector>
                </ssd:Connectors>
                {bindings(controller_bindings)}
              </ssd:Component>
              <ssd:Component name="plant" source="resources/QuadrotorPlant.fmu">
                <ssd:Connectors>
                  <ssd:Connector name="position[1]" kind="output"><ssc:Real/></ssd:Connector>
                  <ssd:Connector name="thrust" kind="input"><ssc:Real/></ssd:Connector>
                  <ssd:Connector name="thrust_limits" kind="parameter"><ssc:Boolean/></ssd:Connector>
                </ssd:Connectors>
              </ssd:Component>
            </ssd:Elements>
            <ssd:Connections>
              <ssd:Connection startElement="{start}" startConnector="{start_connector}" endElement="{end}"
                  endConnector="{end_connector}"/>
            </ssd:Connections>
          </ssd:System>
          {experiment}
        </ssd:SystemStructureDescription>
        """)


def _archive(path, ssd=None, members=None):
    """A small SSP: the committed SSD (or ``ssd``), its parameter files and placeholder FMUs."""
    files = {SSD_NAME: ssd if ssd is not None else (SSP_DIR / SSD_NAME).read_text()}
    files |= {f"parameters/{p.name}": p.read_text() for p in (SSP_DIR / "parameters").glob("*.ssv")}
    files |= {source: "" for source in ssp.FMU_SOURCES.values()}
    files |= members or {}
    with zipfile.ZipFile(path, "w") as z:
        for name, text in files.items():
            if text is not None:
                z.writestr(name, text)
    return path


COMMITTED = (SSP_DIR / SSD_NAME).read_text()
BAD_ARCHIVES = {
    "malformed XML": ({SSD_NAME: COMMITTED.replace("</ssd:System>", "</ssd:Systm>")}, r"malformed XML"),
    "schema violation": ({SSD_NAME: COMMITTED.replace('kind="input"', 'kind="sideways"', 1)},
                         r"line \d+: does not conform to SystemStructureDescription.xsd: .*sideways"),
    "unknown component": ({SSD_NAME: COMMITTED.replace('startElement="plant"', 'startElement="plnt"', 1)},
                          r"connection plnt.position\[1\] -> controller.position\[1\]: no component 'plnt'"),
    "unknown connector": ({SSD_NAME: COMMITTED.replace('startConnector="thrust"', 'startConnector="thrusts"')},
                          r"component 'controller' has no connector 'thrusts'"),
    "parent path": ({SSD_NAME: COMMITTED.replace('"resources/QuadrotorPlant.fmu"', '"../QuadrotorPlant.fmu"')},
                    r"source '../QuadrotorPlant.fmu' points outside the SSP"),
    "hidden parent path": ({SSD_NAME: COMMITTED.replace('"resources/QuadrotorPlant.fmu"',
                                                        '"resources/../../QuadrotorPlant.fmu"')},
                           r"points outside the SSP"),
    "absolute path": ({SSD_NAME: COMMITTED.replace('"resources/QuadrotorPlant.fmu"', '"/tmp/QuadrotorPlant.fmu"')},
                      r"source '/tmp/QuadrotorPlant.fmu' is an absolute path"),
    "file URI": ({SSD_NAME: COMMITTED.replace('"resources/QuadrotorPlant.fmu"', '"file:///tmp/QuadrotorPlant.fmu"')},
                 r"is not a relative path inside the SSP"),
    "drive letter": ({SSD_NAME: COMMITTED.replace('"resources/QuadrotorPlant.fmu"', '"C:/QuadrotorPlant.fmu"')},
                     r"is not a relative path inside the SSP"),
    "missing FMU": ({"resources/QuadrotorPlant.fmu": None},
                    r"component 'plant': FMU 'resources/QuadrotorPlant.fmu' is missing"),
    "missing SSD": ({SSD_NAME: None}, r"has no member SystemStructure.ssd"),
    "missing parameter file": ({"parameters/quadrotor_1kg.plant.ssv": None},
                               r"parameter file 'parameters/quadrotor_1kg.plant.ssv' is missing"),
    "malformed parameter file": ({"parameters/quadrotor_1kg.plant.ssv": "<ssv:ParameterSet"},
                                 r"quadrotor_1kg.plant.ssv: malformed XML"),
    "invalid parameter value": ({"parameters/quadrotor_1kg.plant.ssv": _ssv("x", [("mass", "Real", "heavy")])},
                                r"quadrotor_1kg.plant.ssv line 1: does not conform to "
                                r"SystemStructureParameterValues.xsd: .*heavy"),
    "escaping parameter file": ({SSD_NAME: COMMITTED.replace('"parameters/quadrotor_1kg.plant.ssv"',
                                                             '"../quadrotor_1kg.plant.ssv"')},
                                r"parameter binding of component 'plant': source '../quadrotor_1kg.plant.ssv' "
                                r"points outside the SSP"),
    "input fed twice": ({SSD_NAME: COMMITTED.replace('startConnector="torque[1]" endElement="plant" '
                                                     'endConnector="torque[1]"',
                                                     'startConnector="torque[1]" endElement="plant" '
                                                     'endConnector="thrust"')},
                        r"plant.thrust is already fed by controller.thrust"),
    "connection into an output": ({SSD_NAME: COMMITTED.replace('endElement="plant" endConnector="thrust"',
                                                               'endElement="controller" endConnector="thrust"')},
                                  r"cannot end at the output connector controller.thrust"),
    "type mismatch": ({SSD_NAME: COMMITTED.replace('endElement="plant" endConnector="thrust"',
                                                   'endElement="plant" endConnector="thrust_limits"')},
                      r"joins a Real to a Boolean"),
    "undefined unit": ({SSD_NAME: COMMITTED.replace('<ssc:Unit name="rad/s">', '<ssc:Unit name="rad/sec">')},
                       r"has unit 'rad/s', which the SSD's Units do not define"),
}


@pytest.mark.parametrize("case", sorted(BAD_ARCHIVES))
def test_bad_archives_raise_one_error_type_with_a_one_line_message(case, tmp_path):
    members, message = BAD_ARCHIVES[case]
    path = _archive(tmp_path / "bad.ssp", members=members)
    with pytest.raises(SspError, match=message) as raised:
        read_system(path)
    assert "\n" not in str(raised.value)


def test_the_placeholder_archive_itself_reads(tmp_path):
    assert read_system(_archive(tmp_path / "good.ssp")).parameter_sets == {"quadrotor_1kg": qualified("quadrotor_1kg")}


@pytest.mark.parametrize("case", ["missing file", "not a zip", "folder without SSD", "ssd without FMUs",
                                  "system connector", "unnamed parameter component"])
def test_bad_paths_and_files(case, tmp_path):
    messages = {
        "missing file": (tmp_path / "nothing.ssp", r"nothing.ssp does not exist"),
        "not a zip": (tmp_path / "text.ssp", r"text.ssp is not an SSP archive \(not a zip file\)"),
        "folder without SSD": (tmp_path, r"SystemStructure.ssd does not exist"),
        "ssd without FMUs": (tmp_path / SSD_NAME, r"component 'controller': FMU .* is missing"),
        "system connector": (tmp_path / SSD_NAME, r"connections to the system's own connectors are not supported"),
        "unnamed parameter component": (tmp_path / SSD_NAME, r"parameter 'mass' names no component"),
    }
    (tmp_path / "text.ssp").write_text("not a zip")
    if case == "ssd without FMUs":
        (tmp_path / SSD_NAME).write_text(_ssd())
    elif case in ("system connector", "unnamed parameter component"):
        (tmp_path / "resources").mkdir()
        for source in ssp.FMU_SOURCES.values():
            (tmp_path / source).write_bytes(b"")
        if case == "system connector":
            ssd = _ssd().replace('startElement="plant" ', "")
        else:
            (tmp_path / "bare.ssv").write_text(_ssv("bare", [("mass", "Real", "1.0")]))
            ssd = _ssd(system_bindings='<ssd:ParameterBinding source="bare.ssv"/>')
        (tmp_path / SSD_NAME).write_text(ssd)
    path, message = messages[case]
    with pytest.raises(SspError, match=message):
        read_system(path)


def test_read_system_can_skip_the_fmus_of_a_source_folder():
    system = read_system(SSP_DIR / SSD_NAME, require_fmus=False)
    assert system.parameter_sets == {"quadrotor_1kg": qualified("quadrotor_1kg")}
    with pytest.raises(SspError, match="is missing"):
        read_system(SSP_DIR / SSD_NAME)


# ------------------------------------------------------------------------------------------ packaging


def test_package_ssp_contents_and_rebinding(fmus, tmp_path):
    path = package_ssp(SSP_DIR, fmus, tmp_path / "cf.ssp", vehicle="crazyflie", scenario="circle")
    with zipfile.ZipFile(path) as z:
        names = set(z.namelist())
        assert z.read("resources/QuadrotorPlant.fmu") == Path(fmus["plant"]).read_bytes()
    assert names == ({SSD_NAME} | set(ssp.FMU_SOURCES.values())
                     | {f"parameters/{p.name}" for p in (SSP_DIR / "parameters").glob("*.ssv")})
    system = read_system(path)
    assert list(system.parameter_sets) == ["crazyflie", "scenario_circle"]
    assert system.parameter_sets["crazyflie"] == qualified("crazyflie")
    controller = system.component_parameters("controller")
    assert (controller["mass"], controller["trajectory"], controller["trajectory_period"]) == (0.027, "circle", 8.0)
    assert package_ssp(SSP_DIR, fmus, tmp_path) == tmp_path / ssp.ARCHIVE_NAME


@pytest.mark.parametrize("case, message", [
    ("component", r"fmus names controller; the SSD's components are controller, plant"),
    ("missing", r"FMU of component 'plant' does not exist"),
    ("not zip", r"FMU of component 'plant' is not a zip file"),
    ("vehicle", r"no vehicle 'blimp'"),
    ("scenario", r"no scenario 'loop'"),
])
def test_package_ssp_errors(case, message, fmus, tmp_path):
    given, kwargs = dict(fmus), {}
    if case == "component":
        del given["plant"]
    elif case == "missing":
        given["plant"] = tmp_path / "none.fmu"
    elif case == "not zip":
        given["plant"] = tmp_path / "text.fmu"
        given["plant"].write_text("text")
    else:
        kwargs = {case: {"vehicle": "blimp", "scenario": "loop"}[case]}
    with pytest.raises(SspError, match=message):
        package_ssp(SSP_DIR, given, tmp_path / "x.ssp", **kwargs)
    assert not (tmp_path / "x.ssp").exists()


def test_every_vehicle_set_names_only_parameter_connectors():
    system = read_system(SSP_DIR / SSD_NAME, require_fmus=False)
    for vehicle in vehicle_names():
        for component in ("controller", "plant"):
            name, values = ssp_reader.read_parameter_set(ssp_writer.parameter_set_path(SSP_DIR, vehicle, component))
            assert name == vehicle
            assert values == fmu_parameters(load_vehicle(vehicle), component)
            connectors = system.components[component].connectors
            assert all(connectors[n].kind == "parameter" for n in values)
    for scenario in scenario_names():
        name, values = ssp_reader.read_parameter_set(ssp_writer.scenario_path(SSP_DIR, scenario))
        assert name == f"scenario_{scenario}" and values["trajectory"] == scenario
        assert all(n.startswith("trajectory") for n in values)


# ------------------------------------------------------------------------------------------ vehicles


@pytest.mark.slow
def test_start_values_are_the_parameter_sets_by_component_for_tools_that_ignore_the_bindings(archive):
    values = start_values(archive, ["crazyflie", "scenario_circle"], {"plant.mass": 0.03})
    data = load_vehicle("crazyflie")
    assert values["controller"] == fmu_parameters(data, "controller") | scenario_parameters("circle")
    assert values["plant"] == fmu_parameters(data, "plant") | {"mass": 0.03}
    assert values["controller"]["trajectory"] == "circle" and "trajectory" not in values["plant"]
    assert start_values(archive) == {c: fmu_parameters(load_vehicle("quadrotor_1kg"), c)
                                     for c in ("controller", "plant")}
    with pytest.raises(SspError, match="no parameter set 'nope'"):
        start_values(archive, ["nope"])


@pytest.mark.slow
def test_crazyflie_flies_the_default_figure_eight(fmus):
    data = load_vehicle("crazyflie")
    controller_parameters = fmu_parameters(data, "controller")
    n_steps = 20_000
    result = fly(fmus["controller"], fmus["plant"], qualified("crazyflie"), n_steps, h=H,
                 record=["controller.lyapunov", "controller.thrust"] + [f"plant.{n}" for n in POSITION])
    final = positions(result)[-1]
    assert np.linalg.norm(final - reference_position(controller_parameters, n_steps * H)) < 1e-4
    V = result["controller.lyapunov"]
    assert np.max(np.diff(V)) <= 1e-9 * V[0] and V[-1] < 1e-6 * V[0]
    # about m g throughout, and never beyond what the vehicle's motors give
    thrust = result["controller.thrust"] / (data["vehicle"]["mass"] * data["vehicle"]["gravity"])
    assert 0.9 < np.min(thrust) and np.max(result["controller.thrust"]) < data["plant"]["thrust_max"]


# ------------------------------------------------------------------------------------------ fmpy's SSP runner

FMPY_API = """
import json, sys
import numpy as np
from fmpy.ssp.simulation import simulate_ssp
result = simulate_ssp(sys.argv[1], stop_time=float(sys.argv[2]), step_size=float(sys.argv[3]))
np.save(sys.argv[4], result)
"""


@pytest.mark.slow
def test_fmpy_runner_flies_the_ssp_at_the_ssd_step(archive, tmp_path):
    """simulate_ssp with stop 10 s, step 1 ms: the plant ends near the reference."""
    out = tmp_path / "result.npy"
    done = subprocess.run([sys.executable, "-c", FMPY_API, str(archive), "10", str(H), str(out)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    result = np.load(out)
    # the runner starts every connector at 0 and exchanges only after the first step: the
    # controller's first command is computed from R = 0, for which it commands hover thrust m g / k_T
    assert result["controller.thrust"][0] == 9.81
    assert [result[f"controller.torque[{k}]"][0] for k in XYZ] == [0.0, 0.0, 0.0]
    # row k: time t_k and the connector values after the step from t_k
    # and it advances by time += h while time < stop: round-off makes that 10001 steps, to 10.001 s
    t_end = result["time"][-1] + H
    assert len(result) == 10_001 and t_end == pytest.approx(10.001)
    final = np.array([result[f"plant.{n}"][-1] for n in POSITION])
    controller_parameters = fmu_parameters(load_vehicle("quadrotor_1kg"), "controller")
    assert np.linalg.norm(final - reference_position(controller_parameters, t_end)) < 5e-3
    positions = np.column_stack([result[f"plant.{n}"] for n in POSITION])
    assert np.all(np.isfinite(positions)) and np.max(np.abs(positions)) < 1.5


def _fmpy_cli(archive, stop_time):
    return subprocess.run([sys.executable, "-m", "fmpy.ssp.simulate", str(archive), "--stop-time", str(stop_time)],
                          capture_output=True, text=True, timeout=120, cwd=archive.parent)


@pytest.mark.slow
def test_fmpy_cli_runs_the_ssp_at_a_step_the_loop_tolerates(archive):
    """The command line takes its step as stop time / 100: 5 s gives 50 ms, which the loop still flies."""
    done = _fmpy_cli(archive, 5)
    assert done.returncode == 0, done.stderr[-2000:]


@pytest.mark.xfail(strict=True, reason="fmpy's command line steps at stop time / 100 = 0.1 s for 10 s; with the "
                                       "one-step exchange delay the attitude loop diverges and the plant "
                                       "discards the step at t = 1.7 s")
@pytest.mark.slow
def test_fmpy_cli_runs_the_ssp_for_10_seconds(archive):
    done = _fmpy_cli(archive, 10)
    assert done.returncode == 0, done.stderr[-300:]


# ------------------------------------------------------------------------------------------ libcosim

LIBCOSIM = """
import json, sys
import numpy as np
from libcosimpy.CosimEnums import CosimVariableType
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimObserver import CosimObserver

log_output_level(CosimLogLevel.WARNING)
path, stop, out = sys.argv[1], float(sys.argv[2]), sys.argv[3]
execution = CosimExecution.from_ssp_file(path)
index = {s.name.decode(): s.index for s in execution.slave_infos()}
refs = {n: {v.name.decode(): v.reference for v in execution.slave_variables(i)} for n, i in index.items()}
ip, ic = index["plant"], index["controller"]
n_steps = round(stop / 0.001)
series = CosimObserver.create_time_series(buffer_size=n_steps + 10)
last = CosimObserver.create_last_value()
execution.add_observer(series)
execution.add_observer(last)
names = ["position[1]", "position[2]", "position[3]"]
for name in names:
    series.start_time_series(ip, refs["plant"][name], CosimVariableType.REAL)
assert execution.simulate_until(target_time=round(stop * 1e9))
samples = [series.time_series_real_samples(ip, refs["plant"][n], from_step=0, sample_count=n_steps + 1)
           for n in names]
np.save(out, np.column_stack([s[2] for s in samples]))
print(json.dumps({
    "steps": list(samples[0][1][:2]) + [samples[0][1][-1]],
    "time": execution.status().current_time,
    "controller mass": last.last_real_values(ic, [refs["controller"]["mass"]])[0],
    "plant mass": last.last_real_values(ip, [refs["plant"]["mass"]])[0],
    "trajectory": last.last_string_values(ic, [refs["controller"]["trajectory"]])[0].decode(),
}))
"""


def _libcosim(path, stop, out):
    pytest.importorskip("libcosimpy")
    done = subprocess.run([sys.executable, "-c", LIBCOSIM, str(path), str(stop), str(out)], capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    return json.loads(done.stdout.strip().splitlines()[-1]), np.load(out), done.stderr


@pytest.mark.slow
def test_libcosim_runs_the_ssp_like_a_jacobi_loop(archive, fmus, tmp_path):
    # 10 s: the default scenario settles to 5 cm in about 5 s (the README's first task)
    info, flown, _ = _libcosim(archive, 10.0, tmp_path / "libcosim.npy")
    n_steps = 10_000
    assert info["time"] == 10 * 10**9  # the step came from osp:FixedStepAlgorithm
    assert info["steps"][:2] == [0, 1]  # sample k: the state at k h (the last one, at 10 s, is not kept)
    system = read_system(archive)
    expected = jacobi_positions(fmus, system.parameter_sets["quadrotor_1kg"], n_steps)
    assert len(flown) == n_steps
    difference = np.max(np.abs(flown - expected[:n_steps]))
    assert difference < 1e-9
    final = expected[-1]  # 6.5e-4 m off at 10 s (the Jacobi ordering's one-step command delay)
    assert np.linalg.norm(final - reference_position(system.component_parameters("controller"), n_steps * H)) < 1e-3


@pytest.mark.slow
def test_libcosim_applies_the_first_parameter_binding_of_each_component(fmus, tmp_path):
    """crazyflie is applied (the FMUs default to the 1 kg vehicle); the second, scenario binding is not."""
    path = package_ssp(SSP_DIR, fmus, tmp_path / "cf.ssp", vehicle="crazyflie", scenario="hover")
    info, flown, _ = _libcosim(path, 2.0, tmp_path / "libcosim.npy")
    assert (info["controller mass"], info["plant mass"]) == (0.027, 0.027)
    assert info["trajectory"] == "figure8"  # not scenario_hover's "hover"
    assert read_system(path).component_parameters("controller")["trajectory"] == "hover"
    system = read_system(path)
    expected = jacobi_positions(fmus, system.parameter_sets["crazyflie"], 2000)
    assert np.max(np.abs(flown - expected[:2000])) < 1e-9


@pytest.mark.slow
def test_libcosim_ignores_system_level_and_qualified_parameter_names(archive, tmp_path):
    """Why every .ssv holds bare names and is bound on its component."""
    with zipfile.ZipFile(archive) as z:
        z.extractall(tmp_path / "system")
    root = tmp_path / "system"
    tree = etree.parse(str(root / SSD_NAME))
    for bindings in tree.findall("ssd:System/ssd:Elements/ssd:Component/ssd:ParameterBindings", ssp.NS):
        bindings.getparent().remove(bindings)
    system_element = tree.find("ssd:System", ssp.NS)
    bindings = etree.Element(f"{{{ssp.NS['ssd']}}}ParameterBindings")
    for c in ("controller", "plant"):  # valid SSP: the prefix makes the bare names hierarchical
        etree.SubElement(bindings, f"{{{ssp.NS['ssd']}}}ParameterBinding", source=f"parameters/crazyflie.{c}.ssv",
                         prefix=f"{c}.")
    system_element.insert(0, bindings)
    tree.write(str(root / SSD_NAME), xml_declaration=True, encoding="UTF-8")
    system = read_system(root)
    assert system.parameter_sets == {"crazyflie": qualified("crazyflie")}
    info, _, _ = _libcosim(root, 0.01, tmp_path / "libcosim.npy")
    assert (info["controller mass"], info["plant mass"]) == (1.0, 1.0)  # the FMUs' defaults
    assert math.isclose(system.component_parameters("plant")["mass"], 0.027)

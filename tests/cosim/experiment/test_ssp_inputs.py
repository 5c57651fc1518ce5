"""SSP systems a user can get wrong, generated from examples/ssp/pumped_tank: each is an
``ExperimentError`` (exit 2) that names the SSD and what it says, never a hang or a crash;
and the communication step an SSD proposes is used or reported.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import pytest
from repo_paths import REPO

from cosim.experiment.bindings import StepHintWarning, bind
from cosim.experiment.loader import load_experiment
from cosim.experiment.schema import ExperimentError

EXAMPLE = REPO / "examples" / "ssp"
NAMESPACES = (
    'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
    'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
    'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"'
)


@pytest.fixture
def pumped_tank(tmp_path, drain_tank_fmu, pump_station_fmu) -> Path:
    system = shutil.copytree(EXAMPLE / "pumped_tank", tmp_path / "pumped_tank")
    shutil.copy(drain_tank_fmu, system / "resources")
    shutil.copy(pump_station_fmu, system / "resources")
    shutil.copy(EXAMPLE / "pumped_tank.toml", tmp_path)
    return system


def edited(pumped_tank: Path, *edits: tuple[str, str]) -> Path:
    ssd = pumped_tank / "SystemStructure.ssd"
    text = ssd.read_text()
    for old, new in edits:
        assert old in text
        text = text.replace(old, new)
    ssd.write_text(text)
    return ssd


def test_a_loop_of_system_connectors_feeding_a_parameter_ends_with_an_error_not_a_hang(tmp_path, drain_tank_fmu):
    # inside 'inner': x -> y and x -> tank.area; outside: inner.y -> inner.x; a value bound to inner.q
    system = tmp_path / "looped"
    (system / "resources").mkdir(parents=True)
    shutil.copy(drain_tank_fmu, system / "resources")
    connector = '<ssd:Connector name="{}" kind="{}"><ssc:Real/></ssd:Connector>'
    (system / "SystemStructure.ssd").write_text(
        f'<?xml version="1.0"?>\n<ssd:SystemStructureDescription {NAMESPACES} version="1.0" name="looped">'
        '<ssd:System name="top"><ssd:Elements><ssd:System name="inner"><ssd:Connectors>'
        + connector.format("x", "input")
        + connector.format("y", "output")
        + connector.format("q", "parameter")
        + "</ssd:Connectors><ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>"
        '<ssv:ParameterSet version="1.0" name="p"><ssv:Parameters><ssv:Parameter name="q"><ssv:Real value="1"/>'
        "</ssv:Parameter></ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding>"
        '</ssd:ParameterBindings><ssd:Elements><ssd:Component name="tank" source="resources/drain_tank.fmu">'
        "<ssd:Connectors>" + connector.format("area", "parameter") + "</ssd:Connectors></ssd:Component>"
        '</ssd:Elements><ssd:Connections><ssd:Connection startConnector="x" endConnector="y"/>'
        '<ssd:Connection startConnector="x" endElement="tank" endConnector="area"/></ssd:Connections></ssd:System>'
        '</ssd:Elements><ssd:Connections><ssd:Connection startElement="inner" startConnector="y" endElement="inner" '
        'endConnector="x"/></ssd:Connections></ssd:System></ssd:SystemStructureDescription>\n'
    )
    result = subprocess.run(
        [sys.executable, "-m", "cosim.cli", "inspect", str(system)], capture_output=True, text=True, timeout=60
    )
    assert result.returncode == 2, result.stderr
    assert "connections through system connectors form a loop at inner." in result.stderr


def test_two_components_of_one_name_are_refused(pumped_tank):
    from cosim.experiment.ssd import read_system_structure

    edited(pumped_tank, ('<ssd:System name="station"', '<ssd:System name="tank"'))
    with pytest.raises(ExperimentError, match=r"system 'plant' has several elements named 'tank'; element names"):
        read_system_structure(pumped_tank)


def test_an_ssd_unit_that_contradicts_the_fmu_is_refused(tmp_path, pumped_tank):
    # tank.outflow is connected to nothing, so no conversion inside the SSD: the FMU declares m3/s
    edited(
        pumped_tank,
        (
            '<ssd:Connector name="outflow" kind="output"><ssc:Real unit="m3/s"/>',
            '<ssd:Connector name="outflow" kind="output"><ssc:Real unit="l/s"/>',
        ),
    )
    with pytest.raises(ExperimentError) as refused:
        load_experiment(tmp_path / "pumped_tank.toml")
    assert str(refused.value) == (
        f"{pumped_tank}: connector tank.outflow is in l/s in the SSD but {pumped_tank}/resources/drain_tank.fmu "
        "declares 'outflow' in m3/s; the master converts no units, write m3/s in the SSD"
    )


def test_an_empty_unit_is_no_unit(pumped_tank):
    from cosim.experiment.ssd import read_system_structure
    from cosim.experiment.system import flatten

    edited(
        pumped_tank,
        (
            '<ssd:Connector name="inflow" kind="input"><ssc:Real unit="m3/s"/>',
            '<ssd:Connector name="inflow" kind="input"><ssc:Real unit=""/>',
        ),
    )
    flat = flatten(read_system_structure(pumped_tank))  # no "unit conversions (... in m3/s -> ... in )"
    assert ("station.pumps.total_flow", "tank.inflow") in flat.connections
    tank = flat.components["tank"]
    assert next(c for c in tank.connectors if c.name == "inflow").unit is None


def test_a_connector_missing_from_its_fmu_is_named_as_the_ssd_writes_it(tmp_path, pumped_tank):
    edited(
        pumped_tank,
        ('<ssd:Connector name="level" kind="output">', '<ssd:Connector name="levl" kind="output">'),
        ('startElement="tank" startConnector="level"', 'startElement="tank" startConnector="levl"'),
    )
    with pytest.raises(ExperimentError) as refused:
        load_experiment(tmp_path / "pumped_tank.toml")
    message = str(refused.value)
    assert message.startswith(
        f"{pumped_tank}: system 'plant': connection tank.levl -- station.level_in: "
        f"{pumped_tank}/resources/drain_tank.fmu has no variable 'levl' (component 'tank'; closest names: level"
    )
    assert "connection[0]" not in message


OSP_STEP = (
    '<ssd:DefaultExperiment startTime="0"><ssd:Annotations><ssc:Annotation type="com.opensimulationplatform">'
    '<osp:Algorithm xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations">'
    '<osp:FixedStepAlgorithm baseStepSize="0.025"/></osp:Algorithm></ssc:Annotation></ssd:Annotations>'
    "</ssd:DefaultExperiment>\n</ssd:SystemStructureDescription>"
)


def test_the_step_an_ssd_proposes_is_used_without_a_window_step_and_reported_when_it_differs(tmp_path, pumped_tank):
    ssd = edited(pumped_tank, ("</ssd:SystemStructureDescription>", OSP_STEP))
    experiment_file = tmp_path / "pumped_tank.toml"
    written = experiment_file.read_text()
    experiment_file.write_text(written.replace("step = 0.05  #", "#"))
    experiment, _ = load_experiment(experiment_file)
    assert bind(experiment, experiment_file).step == 0.025
    experiment_file.write_text(written)
    experiment, _ = load_experiment(experiment_file)
    with pytest.warns(StepHintWarning) as warned:
        assert bind(experiment, experiment_file).step == 0.05
    assert str(warned[0].message) == (
        f"{experiment_file}: window.step = 0.05 s, but {ssd}: FixedStepAlgorithm baseStepSize proposes 0.025 s; "
        "the file's step is used"
    )
    experiment_file.write_text(written.replace("step = 0.05", "step = 0.025"))
    experiment, _ = load_experiment(experiment_file)
    with warnings.catch_warnings():
        warnings.simplefilter("error", StepHintWarning)
        bind(experiment, experiment_file)


def test_a_non_numeric_step_hint_is_refused(pumped_tank):
    from cosim.experiment.ssd import read_system_structure

    edited(pumped_tank, ("</ssd:SystemStructureDescription>", OSP_STEP.replace('"0.025"', '"fast"')))
    with pytest.raises(ExperimentError, match=r"FixedStepAlgorithm baseStepSize='fast' is not a positive step"):
        read_system_structure(pumped_tank)


NAN_TANK = """
[[fmu]]
path = "{fmu}"
instance = "tank"
parameters = {{ nan_time = 0.3 }}

[[action]]
name = "inflow"
input = "inflow"
levels = [0.05, 0.2]

[[sensor]]
output = "level"

[window]
step = {step}
samples = 2

[schedule]
prelearning = 2
active = 2
"""


@pytest.mark.parametrize(("step", "hinted"), [(0.1, True), (0.05, False)])
def test_a_nan_suggests_the_fmus_own_step_when_the_step_is_larger(tmp_path, drain_tank_fmu, step, hinted):
    from cosim.master.run import run_experiment
    from cosim.study.results import read_summary

    path = tmp_path / "tank.toml"
    path.write_text(NAN_TANK.format(fmu=drain_tank_fmu, step=step))
    run_dir = run_experiment(path, [0], out=tmp_path / "run")
    (failure,) = read_summary(run_dir)["failures"]
    assert "level = nan" in failure["error"]
    # tests/foreign/drain_tank.xml: DefaultExperiment stepSize="0.05"
    hint = "the communication step, 0.1 s, is larger than the FMU's own DefaultExperiment stepSize, 0.05 s"
    assert (hint in failure["error"]) is hinted and ("try [window] step = 0.05" in failure["error"]) is hinted


def test_an_input_the_ssd_connects_and_an_action_sets_names_the_ssd_connection(tmp_path, pumped_tank):
    experiment_file = tmp_path / "pumped_tank.toml"
    text = experiment_file.read_text()
    experiment_file.write_text(text.replace('input = "tank.valve_setting"', 'input = "tank.inflow"'))
    experiment, _ = load_experiment(experiment_file)
    with pytest.raises(ExperimentError) as refused:
        bind(experiment, experiment_file)
    assert str(refused.value) == (
        f"{experiment_file}: action[1].input: tank.inflow is already set by "
        f"{pumped_tank}: system 'plant': connection station.flow_out -- tank.inflow"
    )

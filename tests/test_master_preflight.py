"""Pre-flight check: one test per error (and per warning), each asserting the message.

The FMUs are real: small pythonfmu FMUs (``master_fmus``) and copies of them with one
thing changed in the archive (FMI version, interface, binary, variable types, units,
declared dependencies).
"""

import re

import master_fmus as mf
import pytest

import orchestrator
from orchestrator import PreflightError
from orchestrator.cli import main
from orchestrator.engine.preflight import preflight
from orchestrator.engine.ssp import read_system
from orchestrator.study.api import check


def report_for(tmp_path, step=0.1, stop=1.0, **ssd):
    system = read_system(mf.write_ssd(tmp_path, stop=stop, step=step, **ssd))
    return preflight(system, step=step, stop=stop)


def only(report, status, check_name):
    found = [c for c in report.checks if c.status == status and c.check == check_name]
    assert len(found) == 1, report.table()
    return found[0]


def gain_with(name, edit):
    return mf.variant(mf.gain_fmu(), name, edit_xml=edit)


def with_unit(var, unit):
    def edit(xml):
        return re.sub(rf'(<ScalarVariable name="{var}"[^>]*>\s*<Real)', rf'\1 unit="{unit}"', xml)
    return edit


def feedthrough(xml):
    return mf.set_dependencies(xml, {"y": ["u"]})


def no_feedthrough(xml):
    return mf.set_dependencies(xml, {"y": []})


# -- a clean system ---------------------------------------------------------------------

def test_clean_system_passes_and_prints_a_table(tmp_path):
    integrator = mf.variant(mf.integrator_fmu(), "integrator_declared",
                            edit_xml=lambda x: mf.set_dependencies(x, {"x": []}))
    report = report_for(tmp_path, components={"a": gain_with("gain_feedthrough", feedthrough),
                                              "b": integrator},
                        connections=[("a.y", "b.u"), ("b.x", "a.u")])
    assert report.ok and not report.warnings, report.table()
    table = report.table()
    assert table.splitlines()[0].split() == ["status", "item", "check", "detail"]
    assert "a.y -> b.u" in table and "Gauss-Seidel order  a, b" in table
    assert table.endswith("0 error(s), 0 warning(s)")
    report.raise_for_errors()  # no error, no exception


# -- per component ----------------------------------------------------------------------

def test_unreadable_fmu(tmp_path):
    bad = tmp_path / "broken.fmu"
    bad.write_bytes(b"this is not a zip archive")
    report = report_for(tmp_path, components={"a": bad}, connections=[])
    c = only(report, "error", "FMU file")
    assert c.detail.startswith("FMU broken.fmu: not a readable FMU")


def test_fmu_without_model_description(tmp_path):
    bad = mf.variant(mf.gain_fmu(), "gain_no_md", drop=("modelDescription.xml",))
    report = report_for(tmp_path, components={"a": bad}, connections=[])
    assert only(report, "error", "FMU file").detail == "FMU gain_no_md.fmu: no modelDescription.xml"


@pytest.mark.parametrize("version", ["1.0", "4.0"])
def test_fmi_version(tmp_path, version):
    fmu = gain_with(f"gain_fmi{version}",
                    lambda x: x.replace('fmiVersion="2.0"', f'fmiVersion="{version}"'))
    report = report_for(tmp_path, components={"a": fmu}, connections=[])
    assert only(report, "error", "FMI version").detail == (
        f"gain_fmi{version}.fmu is FMI {version}; the master runs FMI 2.0 and FMI 3.0 FMUs "
        "(Co-Simulation and Model Exchange): export the model as one")


def test_fmi2_description_labelled_fmi3_is_refused(tmp_path):
    """An FMI 2.0 description that says fmiVersion 3.0 has none of FMI 3.0's elements."""
    fmu = gain_with("gain_fmi3", lambda x: x.replace('fmiVersion="2.0"', 'fmiVersion="3.0"'))
    report = report_for(tmp_path, components={"a": fmu}, connections=[])
    assert only(report, "error", "FMU file").detail.startswith(
        "FMU gain_fmi3.fmu: cannot read modelDescription.xml")


def test_model_exchange_only(tmp_path):
    fmu = gain_with("gain_me", lambda x: x.replace("<CoSimulation", "<ModelExchange"))
    report = report_for(tmp_path, components={"a": fmu}, connections=[])
    assert only(report, "ok", "interface").detail == (
        "ModelExchange (mw_gain; 0 state(s), 0 event indicator(s)), integrated by CVode between "
        "communication points")
    assert report.interfaces == {"a": "ModelExchange"}


def test_no_interface(tmp_path):
    fmu = gain_with("gain_none", lambda x: re.sub(r"<CoSimulation[^>]*/>", "", x))
    report = report_for(tmp_path, components={"a": fmu}, connections=[])
    assert only(report, "error", "interface").detail == (
        "component 'a' (gain_none.fmu): the FMU has neither a CoSimulation nor a ModelExchange "
        "interface")


def test_no_binary_for_this_platform(tmp_path):
    fmu = mf.variant(mf.gain_fmu(), "gain_win_only", drop=("binaries/linux64/",))
    report = report_for(tmp_path, components={"a": fmu}, connections=[])
    assert only(report, "error", "platform binary").detail == (
        "gain_win_only.fmu has no binaries/linux64/mw_gain.so for this platform (linux64); "
        "platforms in the FMU: win64")


def test_ssd_connector_disagrees_with_the_fmu(tmp_path):
    report = report_for(tmp_path, components={"a": mf.gain_fmu()}, connections=[],
                        connectors={"a": [("y", "input", "Integer", None),
                                          ("z", "output", "Real", None)]})
    errors = {c.item: c.detail for c in report.errors}
    assert errors["a.y"] == "kind input but the FMU variable is output; type Integer but the " \
                            "FMU variable is Real"
    assert errors["a.z"] == "the SSD declares connector 'z' but mw_gain.fmu has no such variable"


def test_step_other_than_the_fmus_default_step_is_a_warning(tmp_path, built_fmus):
    report = check("scenario1", "SIC", 0, fmus=built_fmus, step=0.015)
    details = [c.detail for c in report.warnings if c.check == "communication step"]
    assert details == ["h = 0.015 s is neither the FMU's default step 0.01 s nor an integer "
                       "multiple or fraction of it; the FMU may refuse or resample"] * 2


@pytest.mark.parametrize("step, relation", [(0.005, "is 1/2 of"), (0.02, "is 2 x"),
                                            (0.01, "equals")])
def test_step_a_multiple_or_fraction_of_the_default_is_not_warned(built_fmus, step, relation):
    report = check("scenario1", "SIC", 0, fmus=built_fmus, step=step)
    assert [c for c in report.warnings if c.check == "communication step"] == []
    details = {c.item: c.detail for c in report.checks if c.check == "communication step"}
    assert details["plant"].startswith(f"h = {step:g} s {relation} the FMU's default step 0.01 s")


def test_zero_step_is_one_error_and_no_warning(built_fmus):
    report = check("scenario1", "SIC", 0, fmus=built_fmus, step=0.0)
    assert [c.detail for c in report.checks if c.check == "communication step"
            and c.status != "ok"] == ["h = 0.0; give a finite step > 0 s, e.g. --step 0.01"]


# -- parameter bindings -----------------------------------------------------------------

def test_user_parameter_naming_no_variable(built_fmus):
    report = check("scenario1", "SIC", 0, {"controller.b00": 3.0}, fmus=built_fmus)
    c = only(report, "error", "parameter")
    assert c.item == "controller.b00"
    assert c.detail == "HapticController.fmu has no variable 'b00'; did you mean b0?"
    with pytest.raises(PreflightError, match=r"controller\.b00: parameter: HapticController\.fmu "
                                             r"has no variable 'b00'; did you mean b0\?"):
        report.raise_for_errors()


def test_user_parameter_of_the_wrong_type(built_fmus):
    report = check("scenario1", "SIC", 0, {"plant.M": "heavy", "controller.Ts": True},
                   fmus=built_fmus)
    details = {c.item: c.detail for c in report.errors}
    assert details == {"plant.M": "Real variable needs a number, got 'heavy'",
                       "controller.Ts": "Real variable needs a number, got True"}


def test_user_parameter_that_cannot_be_set(built_fmus):
    report = check("scenario1", "SIC", 0, {"plant.x": 1.0}, fmus=built_fmus)
    c = only(report, "error", "parameter")
    assert (c.item, c.detail) == ("plant.x", "output variable with variability continuous "
                                             "cannot be set; only parameters and inputs can")


def test_ssd_binding_the_fmu_lacks_is_a_warning(tmp_path):
    report = report_for(tmp_path, components={"a": mf.gain_fmu()}, connections=[],
                        bindings={"a": {"gain": ("Real", 3.0), "k": ("Real", 4.0)}})
    c = only(report, "warning", "parameter")
    assert (c.item, c.detail) == ("a.gain", "SSD binding ignored: mw_gain.fmu has no variable "
                                            "'gain' (SSP lets a tool skip bindings that do not "
                                            "apply)")
    assert report.start_values["a"] == {"k": 4.0}


def test_integer_out_of_range(built_fmus):
    report = check("scenario1", "SIC", 2**40, fmus=built_fmus)
    assert only(report, "error", "parameter").detail == \
        "1099511627776 does not fit an FMI Integer (32-bit signed)"


# -- connections ------------------------------------------------------------------------

def test_connection_to_a_missing_variable(tmp_path):
    report = report_for(tmp_path, components={"a": mf.gain_fmu(), "b": mf.integrator_fmu()},
                        connections=[("a.yy", "b.u")])
    c = only(report, "error", "connection")
    assert c.item == "a.yy -> b.u"
    assert c.detail == "a's FMU mw_gain.fmu has no variable 'yy'; did you mean y?; its outputs: y"


def test_swapped_plant_without_the_connected_variables(built_fmus, capsys):
    code = main(["run", "--scenario", "scenario1", "--controller", "SIC", "--check",
                 "--fmu", f"plant={mf.gain_fmu()}", "--fmu",
                 f"controller={built_fmus['controller']}"])
    assert code == 2
    out, err = capsys.readouterr()
    assert "plant's FMU mw_gain.fmu has no variable 'v_meas'; its outputs: y" in out
    assert "plant's FMU mw_gain.fmu has no variable 'F_r'; its inputs: u" in out
    assert err.startswith("phri-cosim run: error: pre-flight check failed with ")


def test_connection_between_wrong_causalities(tmp_path):
    report = report_for(tmp_path, components={"a": mf.gain_fmu(), "b": mf.gain_fmu()},
                        connections=[("a.u", "b.y")])
    assert only(report, "error", "connection").detail == \
        "a.u is input, not an output; b.y is output, not an input"


def test_connection_between_types(tmp_path):
    int_in = gain_with("gain_int_input", lambda x: re.sub(
        r'(<ScalarVariable name="u"[^>]*>\s*)<Real', r"\1<Integer", x))
    report = report_for(tmp_path, components={"a": mf.gain_fmu(), "b": int_in},
                        connections=[("a.y", "b.u")])
    assert only(report, "error", "connection").detail == \
        "type Real -> Integer: both ends must have one type"


def test_connection_between_units(tmp_path):
    a = gain_with("gain_y_in_m", with_unit("y", "m"))
    b = gain_with("gain_u_in_N", with_unit("u", "N"))
    report = report_for(tmp_path, components={"a": a, "b": b}, connections=[("a.y", "b.u")])
    assert only(report, "error", "connection").detail == \
        "unit m -> N: both ends must have one unit (unit m is not the dimension of N)"


@pytest.mark.parametrize(("start", "end", "error"), [
    ("N.s/m", "kg/s", None),  # one quantity written two ways (orchestrator.engine.units)
    ("mm", "m", "unit mm -> m: both ends must have one unit (unit mm is m scaled (factor "
                "0.001); both ends need one unit)"),
])
def test_connection_units_compared_by_the_unit_parser(tmp_path, start, end, error):
    a = gain_with(f"gain_y_{start.replace('/', '_').replace('.', '')}", with_unit("y", start))
    b = gain_with(f"gain_u_{end.replace('/', '_')}", with_unit("u", end))
    report = report_for(tmp_path, components={"a": a, "b": b}, connections=[("a.y", "b.u")])
    if error is None:
        assert not [c for c in report.checks if c.check == "connection" and c.status == "error"]
    else:
        assert only(report, "error", "connection").detail == error


def test_input_driven_twice(tmp_path):
    report = report_for(tmp_path, components={"a": mf.gain_fmu(), "b": mf.integrator_fmu(),
                                              "c": mf.gain_fmu()},
                        connections=[("a.y", "c.u"), ("b.x", "c.u")])
    c = only(report, "error", "connection")
    assert (c.item, c.detail) == ("b.x -> c.u", "input c.u is already driven by a.y")


def test_unconnected_input_names_its_start_value(tmp_path):
    report = report_for(tmp_path, components={"a": mf.gain_fmu(), "b": mf.integrator_fmu()},
                        connections=[("a.y", "b.u")], bindings={"b": {"x0": ("Real", 2.0)}})
    c = only(report, "warning", "unconnected input")
    assert (c.item, c.detail) == ("a.u", "not connected; keeps its start value 0.0")
    report2 = report_for(tmp_path, components={"a": mf.gain_fmu()}, connections=[],
                         bindings={"a": {"u": ("Real", 1.5)}})
    assert only(report2, "warning", "unconnected input").detail == \
        "not connected; keeps its bound value 1.5"


# -- direct feedthrough -----------------------------------------------------------------

def test_declared_feedthrough_loop_is_an_error_naming_the_loop(tmp_path):
    g = gain_with("gain_feedthrough", feedthrough)
    report = report_for(tmp_path, components={"g1": g, "g2": g},
                        connections=[("g1.y", "g2.u"), ("g2.y", "g1.u")])
    c = only(report, "error", "direct-feedthrough loop")
    assert c.detail == ("g1.u -> g1.y -> g2.u -> g2.y -> g1.u: every output in this loop "
                        "depends directly on its inputs (an algebraic loop); break it with a "
                        "delay or a component without direct feedthrough")


def test_undeclared_dependencies_make_a_possible_loop_a_warning(tmp_path):
    report = report_for(tmp_path, components={"g1": mf.gain_fmu(), "g2": mf.gain_fmu()},
                        connections=[("g1.y", "g2.u"), ("g2.y", "g1.u")])
    c = only(report, "warning", "direct-feedthrough loop")
    assert c.detail.startswith("g1.u -> g1.y -> g2.u -> g2.y -> g1.u: possible algebraic loop")
    assert report.ok


def test_a_loop_through_a_state_output_is_no_loop(tmp_path):
    state = gain_with("gain_no_feedthrough", no_feedthrough)
    report = report_for(tmp_path, components={"g1": gain_with("gain_feedthrough", feedthrough),
                                              "g2": state},
                        connections=[("g1.y", "g2.u"), ("g2.y", "g1.u")])
    assert not [c for c in report.checks if c.check == "direct-feedthrough loop"]


# -- step and stop time -----------------------------------------------------------------

@pytest.mark.parametrize("step", [0.0, -0.1, float("nan"), float("inf")])
def test_bad_communication_step(tmp_path, step):
    system = read_system(mf.write_ssd(tmp_path, components={"a": mf.gain_fmu()}, connections=[]))
    report = preflight(system, step=step, stop=1.0)
    assert only(report, "error", "communication step").detail == \
        f"h = {step!r}; give a finite step > 0 s, e.g. --step 0.01"


def test_stop_time_shorter_than_one_step(tmp_path):
    """One step of 0.2 s, as fmpy takes it (tests/test_short_runs.py runs it)."""
    report = report_for(tmp_path, step=0.5, stop=0.2, components={"a": mf.gain_fmu()},
                        connections=[])
    assert only(report, "warning", "stop time").detail == \
        ("the run from 0 s to 0.2 s is shorter than one step of 0.5 s; it takes one step "
         "of 0.2 s to 0.2 s, as fmpy does")
    assert not report.errors


@pytest.mark.parametrize("stop", [0.0, -1.0])
def test_stop_time_not_after_the_start(tmp_path, stop):
    report = report_for(tmp_path, step=0.5, stop=stop, components={"a": mf.gain_fmu()},
                        connections=[])
    assert only(report, "error", "stop time").detail == \
        f"the run from 0 s to {stop:g} s: the stop time must be after the start time"


def test_stop_time_not_a_whole_number_of_steps(tmp_path):
    report = report_for(tmp_path, step=0.3, stop=1.0, components={"a": mf.gain_fmu()},
                        connections=[])
    assert only(report, "warning", "stop time").detail == \
        ("1 s is not a whole number of steps of 0.3 s; the run takes 3 steps to "
         "t0 + 3 h = 0.9 s, then a last, shorter step of 0.1 s to 1 s")


def test_bad_gauss_seidel_order(tmp_path):
    system = read_system(mf.write_ssd(tmp_path, components={"a": mf.gain_fmu(),
                                                            "b": mf.integrator_fmu()},
                                      connections=[("a.y", "b.u")]))
    report = preflight(system, step=0.1, stop=1.0, order=["a"])
    assert only(report, "error", "Gauss-Seidel order").detail == \
        "Gauss-Seidel order ['a'] must list each component once: a, b"


# -- the run refuses a system that fails ------------------------------------------------

def test_run_refuses_to_start_and_lists_every_error(tmp_path):
    ssd = mf.write_ssd(tmp_path, components={"a": mf.gain_fmu(), "b": mf.integrator_fmu()},
                       connections=[("a.nope", "b.u"), ("b.x", "a.nope")])
    with pytest.raises(PreflightError) as info:
        orchestrator.run(system=ssd)
    lines = str(info.value).splitlines()
    assert lines[0] == "pre-flight check failed with 2 error(s):"
    assert lines[1].startswith("  - a.nope -> b.u: connection: a's FMU mw_gain.fmu has no "
                               "variable 'nope'")
    assert lines[2].startswith("  - b.x -> a.nope: connection: a's FMU mw_gain.fmu has no "
                               "variable 'nope'")


def test_check_flag_prints_the_table(built_fmus, capsys):
    code = main(["run", "--scenario", "scenario2", "--controller", "VIC", "--check",
                 "--fmu", f"plant={built_fmus['plant']}",
                 "--fmu", f"controller={built_fmus['controller']}"])
    out = capsys.readouterr().out
    assert code == 0
    assert "ok      system                                 Gauss-Seidel order  " \
           "controller, plant" in out
    assert "1700 steps of 0.01 s from 0 s to 17 s" in out
    assert out.rstrip().endswith("0 error(s), 0 warning(s)")

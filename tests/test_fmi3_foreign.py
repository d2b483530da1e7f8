"""FMI 3.0 FMUs of our own making (tests/fmi3_fmus.c: Van der Pol, a bouncing ball with a
state event, a ticker with time events; each Model Exchange and Co-Simulation) through our
master (``orchestrator.engine.single``: FMI 3.0 CS via ``fmi3.FMU3Instance``, ME via
``fmi3_me.FMU3MEInstance`` and CVode) against ``fmpy.simulate_fmu``: to 1e-9 in
co-simulation, to the solver's tolerance in Model Exchange."""

import fmi3_fmus
import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.validation import validate_fmu
from tools import need

from orchestrator.engine.single import simulate_fmu as ours

STOP, H, RTOL = 2.0, 0.01, 1e-9


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    cc = need("cc", "the test compiles its FMI 3.0 FMUs")
    out = tmp_path_factory.mktemp("own3")
    return {name: fmi3_fmus.build(name, out, cc) for name in fmi3_fmus.MODELS}


def _runs(path, interface):
    ref = simulate_fmu(str(path), fmi_type={"CS": "CoSimulation", "ME": "ModelExchange"}[
        interface], stop_time=STOP, output_interval=H, step_size=H, relative_tolerance=RTOL)
    sim = ours(str(path), stop_time=STOP, step=H, interface=interface, solver="CVode",
               relative_tolerance=RTOL).timeseries
    return ref, sim


@pytest.mark.parametrize("name", list(fmi3_fmus.MODELS))
def test_own_fmi3_fmus_pass_fmpy_validation(fmus, name):
    assert validate_fmu(str(fmus[name])) == []


@pytest.mark.parametrize("name", list(fmi3_fmus.MODELS))
@pytest.mark.parametrize("interface,tol", [("CS", 1e-9), ("ME", 1e-6)])
def test_master_matches_fmpy(fmus, name, interface, tol):
    ref, sim = _runs(fmus[name], interface)
    cols = [c for c in ref.dtype.names if c != "time"]
    assert list(sim.columns) == ["time", *cols]
    assert len(sim) == len(ref)  # the same rows, events included (ME records both limits)
    assert np.max(np.abs(sim["time"].to_numpy() - ref["time"])) <= (1e-12 if interface == "CS"
                                                                    else tol)  # event times
    for c in cols:
        assert np.max(np.abs(sim[c].to_numpy() - ref[c])) <= tol, c
    if name == "Bounce3":  # the ball bounced: the velocity turned up at the floor
        assert sim["v"].min() < -3.0 and sim["v"].max() > 2.0 and sim["h"].min() > -1e-6
    if name == "Ticker3":  # a time event every 0.25 s
        assert sim["n"].iloc[-1] == ref["n"][-1] == round(STOP / 0.25)
    if name == "VanDerPol3":
        assert np.ptp(sim["x0"].to_numpy()) > 1.5  # it moves: from 2 down past 0.5

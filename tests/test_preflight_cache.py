"""The pre-flight check of a batch host, done once per system (``PreflightCache``): the
report of every run is the one an uncached check makes, check for check and in order,
and what depends on the system alone is not computed again."""

import os

import master_fmus as mf

from orchestrator.engine import preflight as pf
from orchestrator.engine.simulate import bind_parameters
from orchestrator.engine.ssp import read_system


def _report(system_path, values, cache=None, step=0.1, stop=1.0):
    system = read_system(system_path)
    user = bind_parameters(system, values)
    return pf.preflight(system, step=step, stop=stop, user_parameters=user, cache=cache)


def _same(a, b):
    assert a.as_list() == b.as_list()
    assert a.start_values == b.start_values
    assert a.order == b.order and a.interfaces == b.interfaces
    assert {n: m and m.sha256 for n, m in a.models.items()} == \
        {n: m and m.sha256 for n, m in b.models.items()}


def test_cached_reports_equal_uncached_ones_run_by_run(tmp_path, monkeypatch):
    ssd = mf.write_ssd(tmp_path, components={"a": mf.gain_fmu(), "b": mf.integrator_fmu()},
                       connections=[("a.y", "b.u")], bindings={"b": {"x0": ("Real", 2.0)}})
    calls = {"component": 0, "connections": 0, "loops": 0, "order": 0}
    for name, key in (("_check_component", "component"), ("_connection_checks", "connections"),
                      ("feedthrough_loops", "loops"), ("gauss_seidel_order", "order")):
        original = getattr(pf, name)

        def counted(*args, _original=original, _key=key, **kwargs):
            calls[_key] += 1
            return _original(*args, **kwargs)
        monkeypatch.setattr(pf, name, counted)
    cache = pf.PreflightCache()
    # runs that differ in their bindings: values, an unconnected input bound, a bad value
    runs = [{}, {"b.x0": 3.5}, {"a.u": 1.25}, {"a.k": "heavy"}, {"b.x0": -1.0, "a.k": 2.0}]
    clean = 0
    for values in runs:
        cached = _report(ssd, values, cache)
        plain = _report(ssd, values)
        _same(cached, plain)
        clean += plain.ok
    assert clean == len(runs) - 1  # only "heavy" is refused
    unconnected = [c for c in _report(ssd, {"a.u": 1.25}, cache).checks
                   if c.check == "unconnected input"]
    assert [c.detail for c in unconnected] == ["not connected; keeps its bound value 1.25"]
    assert any(c.status == "error" for c in _report(ssd, {"a.k": "heavy"}, cache).checks)
    # the uncached reports computed everything each time; the cached ones once in all
    n = len(runs)
    assert calls["component"] == 2 * n + 2  # two components, n uncached reports, one cached
    assert calls["connections"] == n + 1
    assert calls["loops"] == n + 1
    assert calls["order"] == clean + 1  # a report with errors has no order


def test_a_new_step_or_a_changed_fmu_is_checked_again(tmp_path):
    fmu = tmp_path / "gain.fmu"
    fmu.write_bytes(mf.gain_fmu().read_bytes())
    ssd = mf.write_ssd(tmp_path, components={"a": fmu}, connections=[])
    cache = pf.PreflightCache()
    first = _report(ssd, {}, cache, step=0.1)
    other = _report(ssd, {}, cache, step=0.05, stop=1.0)
    _same(other, _report(ssd, {}, step=0.05, stop=1.0))
    def step_check(report):
        return [c.detail for c in report.checks if c.item == "a" and c.check ==
                "communication step"]
    assert step_check(first) != step_check(other)  # the step is in the component's checks
    # the FMU replaced by one whose binary is missing: the cache must not hide it
    broken = mf.variant(mf.gain_fmu(), "gain_no_binary",
                        drop=("binaries/linux64/",))
    fmu.write_bytes(broken.read_bytes())
    st = os.stat(fmu)
    os.utime(fmu, ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))
    again = _report(ssd, {}, cache, step=0.1)
    assert [c.check for c in again.errors] == ["platform binary"]
    _same(again, _report(ssd, {}, step=0.1))

"""The cost of a communication step without events, in both step loops: a system of two
Co-Simulation counters (tests/foreign_fmus.py, ``a.F -> b.u``), 50,000 steps of 1 ms, the
CPU time of ``Master.run`` (``time.process_time``, less disturbed by other processes than
the wall clock), the minimum and median of ``--repeat`` runs.

Run it on two checkouts to compare them (the master of the checkout on ``PYTHONPATH``)::

    PYTHONPATH=CHECKOUT python CHECKOUT/benchmarks/event_path.py [--repeat 5] [--loop python]

It needs a C compiler (the counters are compiled from C).
"""

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

TESTS = Path(__file__).resolve().parents[1] / "tests"


def measure(loop, repeat, steps=50_000, step=0.001):
    os.environ["PHRI_COSIM_STEP_LOOP"] = loop
    sys.path.insert(0, str(TESTS))
    import foreign_fmus as ff
    import master_fmus as mf

    from orchestrator.engine.master import Master
    from orchestrator.engine.simulate import check_system, load_system

    stop = steps * step
    with tempfile.TemporaryDirectory() as tmp:
        ssd = mf.write_ssd(Path(tmp), components={"a": ff.counter_fmu(), "b": ff.counter_fmu()},
                           connections=[("a.F", "b.u")], stop=stop, step=step)
        system = load_system(ssd)
        report = check_system(system, step, 0.0, stop, "gauss-seidel", set())
        times = []
        for _ in range(repeat):
            master = Master(system, report.models, report.start_values, step=step, start=0.0,
                            stop=stop, order=report.order)
            t = time.process_time()
            result = master.run()
            times.append(time.process_time() - t)
            if not result.complete:
                raise SystemExit(f"the run failed: {result.error}")
        return result.loop, times


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--loop", choices=("c", "python"), action="append",
                        help="only this step loop (repeatable; default both)")
    args = parser.parse_args(argv)
    import orchestrator

    print(f"orchestrator from {Path(orchestrator.__file__).parent}")
    for loop in args.loop or ("c", "python"):
        ran, times = measure(loop, args.repeat)
        per_step = [1e6 * t / 50_000 for t in times]
        print(f"{ran:>6} loop: {min(per_step):.3f} us/step minimum, "
              f"{statistics.median(per_step):.3f} median ({args.repeat} runs of 50,000 steps)")


if __name__ == "__main__":
    main()

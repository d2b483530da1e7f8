"""What a master works out from a system and its instances, kept across runs: ``MasterPlans``.

For every run the master lays out its value tables from the components, the connections
and the FMUs (``Master._plan_variables``), compiles its calls against the instances
(``Master._compile``: the value tables, the input buffers, the ctypes functions and value
references) and packs them into the compiled loop's structures (``steploop.Plan``). None
of it depends on a run's start values, grid or scenario. A batch run host runs one system
over and over with the same pooled, reset instances (``orchestrator.study.batch.runners``):
``Master(..., plans=MasterPlans())`` does each of the three once and replays it while what
it was made from is the same, and makes it again otherwise:

- the layout: the component names, the connections, the models (by identity; the host's
  pre-flight cache hands out the same ones) and the recorded variables;
- the compiled calls: the layout and the instances (by identity and component pointer; a
  fresh instance, after a failure, compiles again);
- the packed plan: the compiled calls and the algorithm; each run points it at its own
  grid and recording table (``steploop.Plan.retarget``).

A replayed compile starts from zeroed value tables and input buffers, as a fresh one does,
so a run's results never depend on the run before it (``tests/test_master_reuse.py``).
"""

import ctypes

from . import steploop

LAYOUT = ("real_index", "int_index", "reads", "recorded", "units", "inputs", "storage",
          "finite")
COMPILED = ("R_c", "I_c", "compiled", "rec_real", "rec_int")


class MasterPlans:
    """The last layout, compiled calls and packed plan of one system's master (the
    objects they were made from kept alive, so that their identities stay theirs)."""

    def __init__(self):
        self._interfaces = None  # (key, the interfaces, the fixed-step ones, the models)
        self._layout = None  # (key, the LAYOUT values, the models)
        self._compiled = None  # (key, the COMPILED values)
        self._packed = None  # (key, steploop.Plan)
        # hits, for the tests
        self.replayed = {"interfaces": 0, "layout": 0, "compiled": 0, "packed": 0}

    def interfaces(self, master, requested):
        """``master._choose_interfaces(requested)`` (copies), or its last result when made
        from the same components, implementations, models and request."""
        system, models = master.system, master.models
        key = (tuple((n, c.implementation, id(models[n])) for n, c in system.components.items()),
               None if requested is None else tuple(requested.items()))
        hit = self._interfaces
        if hit is None or hit[0] != key:
            chosen, fixed = master._choose_interfaces(requested)
            # the models kept alive with the key, so that their identities stay theirs
            hit = self._interfaces = (key, chosen, fixed, tuple(models.values()))
        else:
            self.replayed["interfaces"] += 1
        return dict(hit[1]), list(hit[2])

    def layout(self, master, record):
        """``master._plan_variables(record)``, or its last result when made from the same."""
        system, models = master.system, master.models
        key = (tuple(system.components), tuple(system.connections),
               tuple((n, id(models[n])) for n in system.components),
               None if record is None else tuple(record))
        hit = self._layout
        if hit is not None and hit[0] == key:
            for name, value in zip(LAYOUT, hit[1], strict=True):
                setattr(master, name, value)
            self.replayed["layout"] += 1
            return
        master._plan_variables(record)
        self._layout = (key, tuple(getattr(master, a) for a in LAYOUT),
                        tuple(models.values()))
        self._compiled = self._packed = None

    def compile(self, master, instances):
        """``master._compile(instances)``, or its last result (zeroed) for the same
        instances."""
        key = tuple((n, id(inst), inst.component) for n, inst in instances.items())
        hit = self._compiled
        if hit is None or hit[0] != key:
            master._compile(instances)  # the instances are kept alive in master.compiled
            self._compiled = (key, tuple(getattr(master, a) for a in COMPILED))
            self._packed = None
            return
        R_c, I_c, compiled, rec_real, rec_int = hit[1]
        for table in (R_c, I_c):  # as a fresh compile's ctypes arrays: zeros
            ctypes.memset(table, 0, ctypes.sizeof(table))
        for cc in compiled.values():
            for s in cc.sets:
                ctypes.memset(s[3], 0, ctypes.sizeof(s[3]))
        master.R_c, master.I_c, master.compiled = R_c, I_c, compiled
        master.R, master.I = R_c, I_c
        master.rec_real, master.rec_int = rec_real, rec_int
        self.replayed["compiled"] += 1

    def packed(self, ordered, *, jacobi, **run):
        """``steploop.Plan(ordered, jacobi=..., **run)``, or the last one for the same
        compiled components and algorithm, retargeted at this run (``run``: the grid, the
        value tables and the recording, as the constructor takes them)."""
        # all kept alive by the plan (its ordered components, its value tables)
        key = (tuple(id(cc) for cc in ordered), bool(jacobi), id(run["R_c"]), id(run["I_c"]))
        hit = self._packed
        if hit is not None and hit[0] == key:
            for compiled_only in ("R_c", "I_c", "rec_real", "rec_int"):  # the plan has them
                del run[compiled_only]
            hit[1].retarget(**run)
            self.replayed["packed"] += 1
            return hit[1]
        plan = steploop.Plan(ordered, jacobi=jacobi, **run)
        self._packed = (key, plan)
        return plan

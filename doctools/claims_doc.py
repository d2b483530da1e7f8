"""Regenerate the generated sections of docs/claims.md from the code.

    python -m doctools.claims_doc docs/claims.md [--seeds 10]

Runs the default batch (the four controllers x scenario1, scenario2 x 10 seeds)
through the batch engine with the in-process runner, checks the claim catalogue
(``orchestrator.study.claims``), and rewrites what lies between the markers
``<!-- catalogue:begin -->`` / ``<!-- catalogue:end -->`` (the catalogue) and
``<!-- verdicts:begin -->`` / ``<!-- verdicts:end -->`` (the verdicts with the nominal
human) and ``<!-- population:begin -->`` / ``<!-- population:end -->`` (the verdicts
with a virtual human drawn per seed, ``orchestrator.study.population``). The prose
around them is written by hand.
"""

import argparse
import os
import re
import sys
import tempfile

from orchestrator.study import claims, population
from orchestrator.study.tune import run_and_check

SCENARIOS = ("scenario1", "scenario2")


def _replace(text, name, body):
    pattern = re.compile(rf"(<!-- {name}:begin -->\n).*?(<!-- {name}:end -->)", re.S)
    if not pattern.search(text):
        raise ValueError(f"the page lacks the markers <!-- {name}:begin --> ... "
                         f"<!-- {name}:end -->")
    return pattern.sub(lambda m: m.group(1) + body.rstrip() + "\n" + m.group(2), text)


def verdict_section(seeds=10, params=None, out_dir=None):
    with tempfile.TemporaryDirectory() as tmp:
        results, runs = run_and_check(out_dir or os.path.join(tmp, "batch"), SCENARIOS, seeds,
                                      params or {}, workers=1)
    held, on_mean, total = claims.summary_counts(results)
    order = {s: claims.jerk_cost(s) for s in SCENARIOS}
    symmetric = claims.evaluate(runs, order, claims.catalogue(claims.F_INT_240))
    held_240, on_mean_240, total_240 = claims.summary_counts(symmetric)
    changed = [f"`{a['id']}` ({a['scenario']}): {claims.verdict(a)} with (2.41), "
               f"{claims.verdict(b)} with (2.40), {b['detail']}"
               for a, b in zip(results, symmetric, strict=True) if a["mean"] != b["mean"]]
    second = (f"With the symmetric (2.40) in place of (2.41) for the internal force "
              f"(`{claims.F_INT_240}`, the metric CSV's column): {on_mean_240} of {total_240} "
              f"hold on the mean, {held_240} on the mean and on every seed. The verdicts "
              "that differ:\n\n" + "\n".join(f"- {c}" for c in changed or ["none"]) + "\n")
    return (f"Default batch, {seeds} seeds (`python -m doctools.claims_doc "
            f"docs/claims.md`): {on_mean} of {total} results hold on the mean, {held} on the "
            "mean and on every seed.\n\n" + claims.markdown(results) + "\n\n" + second)


def population_section(seeds=10):
    """The ranges of the population and the catalogue's verdicts with one human per seed."""
    with tempfile.TemporaryDirectory() as tmp:
        results, _ = run_and_check(os.path.join(tmp, "batch"), SCENARIOS, seeds, {},
                                   workers=1, population=True)
    held, on_mean, total = claims.summary_counts(results)
    humans = ["| seed | " + " | ".join(population.DRAWN) + " |",
              "|" + " --- |" * (len(population.DRAWN) + 1)]
    humans += [f"| {k} | " + " | ".join(f"{v:g}" for v in population.draw_human(k).values())
               + " |" for k in range(seeds)]
    return (population.ranges_markdown() + "\n\nThe humans drawn:\n\n" + "\n".join(humans)
            + f"\n\nPopulation batch (`orchestrator/study/data/population_batch.toml`: the "
            f"default batch with `human_population = true`, {seeds} seeds = {seeds} humans): "
            f"{on_mean} of {total} results hold on the mean, {held} on the mean and for every "
            "human.\n\n" + claims.markdown(results) + "\n")


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m doctools.claims_doc")
    parser.add_argument("page")
    parser.add_argument("--seeds", type=int, default=10)
    args = parser.parse_args(argv)
    with open(args.page, encoding="utf-8") as fh:
        text = fh.read()
    text = _replace(text, "catalogue", claims.catalogue_markdown())
    text = _replace(text, "verdicts", verdict_section(args.seeds))
    text = _replace(text, "population", population_section(args.seeds))
    with open(args.page, "w", encoding="utf-8") as fh:
        fh.write(text)
    print(args.page)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The output of ``phri-cosim validate``: a table, JSON, or JUnit XML (one testsuite per
FMU, one testcase per check; a failed ``fmi2-rules`` carries the rule ids)."""

import json
import os
import xml.etree.ElementTree as ET
from dataclasses import asdict


def format_table(results):
    width = max(len(os.path.basename(r.fmu)) for r in results)
    lines = [f"{'FMU':<{width}}  {'check':<14}  {'result':<6}  {'time':>7}  details"]
    for r in results:
        lines.append(f"{os.path.basename(r.fmu):<{width}}  {r.check:<14}  "
                     f"{_verdict(r):<6}  {r.seconds:6.2f}s  {r.summary}")
        lines.extend(f"{'':<{width}}    - {d}" for d in r.details[1:]
                     if not r.passed or d.startswith("warning: "))
    failed = sum(not r.passed for r in results)
    skipped = sum(r.skipped for r in results)
    lines.append(f"{len(results) - failed - skipped} passed, {failed} failed"
                 + (f", {skipped} skipped" if skipped else ""))
    return "\n".join(lines)


def _verdict(r):
    return "SKIP" if r.skipped else ("PASS" if r.passed else "FAIL")


def format_json(results):
    return json.dumps({"passed": all(r.passed for r in results),
                       "results": [asdict(r) for r in results]}, indent=2)


def format_junit(results):
    suites = ET.Element("testsuites", name="phri-cosim validate")
    by_fmu = {}
    for r in results:
        by_fmu.setdefault(r.fmu, []).append(r)
    for fmu, checks in by_fmu.items():
        suite = ET.SubElement(suites, "testsuite", name=os.path.basename(fmu),
                              tests=str(len(checks)),
                              failures=str(sum(not r.passed for r in checks)),
                              skipped=str(sum(r.skipped for r in checks)),
                              time=f"{sum(r.seconds for r in checks):.3f}")
        for r in checks:
            case = ET.SubElement(suite, "testcase", classname=os.path.basename(fmu), name=r.check,
                                 time=f"{r.seconds:.3f}")
            if r.skipped:
                ET.SubElement(case, "skipped", message=r.summary)
            elif r.passed:
                ET.SubElement(case, "system-out").text = "\n".join(r.details)
            else:
                failure = ET.SubElement(case, "failure", message=r.summary)
                if r.rules:
                    failure.set("type", " ".join(r.rules))
                failure.text = "\n".join(r.details)
    ET.indent(suites)
    return ET.tostring(suites, encoding="unicode", xml_declaration=True)


FORMATS = {"table": format_table, "json": format_json, "junit": format_junit}

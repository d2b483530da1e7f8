"""The outcome of one check on one FMU or system."""

from dataclasses import dataclass, field


@dataclass
class CheckResult:
    fmu: str
    check: str
    passed: bool
    seconds: float
    details: list = field(default_factory=list)
    rules: list = field(default_factory=list)  # fmi2-rules: the ids of the violated rules
    skipped: bool = False  # the check does not apply to this FMU (said in details)

    @property
    def summary(self):
        return self.details[0] if self.details else ("ok" if self.passed else "failed")

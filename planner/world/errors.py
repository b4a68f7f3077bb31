"""Planner errors.

PlannerError
  MissionError      a mission file is malformed (carries file, line, column and field path)
  NoPathError       a route query has no solution (carries the reason)
  InfeasiblePlan    a plan or fleet plan breaks the model (carries the validator's findings)
"""

from __future__ import annotations


class PlannerError(Exception):
    """Base class of every error the planner raises."""


class MissionError(PlannerError, ValueError):
    """A mission file is malformed.

    Attributes:
        path: the file.
        line: 1-based line of the offending node (0 when unknown).
        column: 1-based column (0 when unknown).
        field: dotted field path such as ``fleet.drones[2].goal``.
        message: what is wrong.
    """

    def __init__(self, path: str, line: int, column: int, field: str, message: str) -> None:
        self.path = path
        self.line = line
        self.column = column
        self.field = field
        self.message = message
        super().__init__(self.one_line())

    def one_line(self) -> str:
        where = f"{self.path}:{self.line}:{self.column}" if self.line else self.path
        return f"{where}: {self.field}: {self.message}" if self.field else f"{where}: {self.message}"


class NoPathError(PlannerError):
    """A route query has no solution; ``reason`` is one of the ``Infeasible`` reasons."""

    def __init__(self, reason: str, detail: str = "") -> None:
        self.reason = reason
        self.detail = detail
        super().__init__(f"{reason}: {detail}" if detail else reason)


class InfeasiblePlan(PlannerError):
    """A plan breaks the model; ``problems`` lists the validator's findings."""

    def __init__(self, problems: list[str]) -> None:
        self.problems = problems
        super().__init__("; ".join(problems[:5]) + (f" (+{len(problems) - 5} more)" if len(problems) > 5 else ""))

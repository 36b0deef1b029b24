"""Fast Downward backend: runs the planner bundled in the ``up-fast-downward`` wheel.

The wheel ships ``up_fast_downward/downward/fast-downward.py`` plus compiled binaries. We
only locate the package (``importlib.util.find_spec``; importing it would pull in
``unified_planning``, which is not a dependency) and run the driver with
``sys.executable`` on PDDL text written to a temporary directory.
"""

from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from .grounded import Plan, Unsolvable

__all__ = ["FastDownwardPlanner", "FastDownwardError", "fast_downward_script"]

# driver/returncodes.py of Fast Downward
_SOLVED = (0, 1, 2, 3)  # plan found (possibly also out of memory/time afterwards)
_UNSOLVABLE = (10, 11)  # translator / search proved unsolvable
_INPUT_ERRORS = (31, 33, 36)


class FastDownwardError(RuntimeError):
    """Fast Downward failed for a reason other than proving the task unsolvable."""


def fast_downward_script() -> Path:
    spec = importlib.util.find_spec("up_fast_downward")
    if spec is None or not spec.submodule_search_locations:
        raise FastDownwardError("the up-fast-downward package is not installed")
    for loc in spec.submodule_search_locations:
        p = Path(loc) / "downward" / "fast-downward.py"
        if p.is_file():
            return p
    raise FastDownwardError("up_fast_downward/downward/fast-downward.py not found")


_SEARCH_TIME = re.compile(r"Search time: ([0-9.]+)s")
_TOTAL_TIME = re.compile(r"Total time: ([0-9.]+)s")
_EXPANDED = re.compile(r"Expanded (\d+) state")
_EVALUATED = re.compile(r"Evaluated (\d+) state")


class FastDownwardPlanner:
    """``plan(domain_pddl, problem_pddl) -> Plan | Unsolvable`` via a subprocess.

    ``Plan.stats`` carries ``wall_s`` (subprocess wall time) and, when FD prints them,
    ``search_s`` and ``total_s`` (FD's own search / search-component times).
    """

    name = "fast-downward"

    def __init__(self, alias: str = "lama-first", timeout_s: float | None = 300.0,
                 extra_args: tuple[str, ...] = ()):
        self.alias = alias
        self.timeout_s = timeout_s
        self.extra_args = tuple(extra_args)
        self.last_wall_s = 0.0

    def plan(self, domain_pddl: str, problem_pddl: str) -> Plan | Unsolvable:
        script = fast_downward_script()
        with tempfile.TemporaryDirectory(prefix="tamprl-fd-") as tmp:
            d = Path(tmp)
            (d / "domain.pddl").write_text(domain_pddl)
            (d / "problem.pddl").write_text(problem_pddl)
            cmd = [sys.executable, str(script), "--alias", self.alias, "--plan-file", "sas_plan",
                   *self.extra_args, "domain.pddl", "problem.pddl"]
            t0 = time.perf_counter()
            try:
                proc = subprocess.run(cmd, cwd=tmp, capture_output=True, text=True,
                                      timeout=self.timeout_s,
                                      env={**os.environ, "PYTHONHASHSEED": "0"})
            except subprocess.TimeoutExpired:
                raise FastDownwardError(f"Fast Downward timed out after {self.timeout_s} s") from None
            wall = time.perf_counter() - t0
            self.last_wall_s = wall
            out = proc.stdout
            rc = proc.returncode
            if rc in _UNSOLVABLE:
                return Unsolvable(f"Fast Downward proved the task unsolvable (exit {rc})")
            if rc not in _SOLVED:
                tail = (proc.stderr.strip() or out.strip()).splitlines()[-1:] or [""]
                kind = "input error" if rc in _INPUT_ERRORS else "failure"
                raise FastDownwardError(f"Fast Downward {kind} (exit {rc}): {tail[0]}")
            plan_file = d / "sas_plan"
            if not plan_file.is_file():
                raise FastDownwardError(f"Fast Downward exited {rc} without writing a plan")
            actions = parse_sas_plan(plan_file.read_text())
        stats = {"wall_s": wall}
        for key, rx in (("search_s", _SEARCH_TIME), ("total_s", _TOTAL_TIME)):
            m = rx.findall(out)
            if m:
                stats[key] = float(m[-1])
        exp = _EXPANDED.findall(out)
        ev = _EVALUATED.findall(out)
        return Plan(actions, int(exp[-1]) if exp else 0, int(ev[-1]) if ev else 0,
                    "fast-downward", stats)


def parse_sas_plan(text: str) -> list[str]:
    """Lines ``(op arg ...)``; comments (``; cost = ...``) skipped; names lowercased."""
    acts = []
    for line in text.splitlines():
        line = line.strip()
        if not line or line.startswith(";"):
            continue
        acts.append(" ".join(line.lower().split()))
    return acts

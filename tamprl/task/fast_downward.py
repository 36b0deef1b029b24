"""Fast Downward backend: runs the planner bundled in the ``up-fast-downward`` wheel.

The wheel ships ``up_fast_downward/downward/fast-downward.py`` plus compiled binaries. We
only locate the package (``importlib.util.find_spec``; importing it would pull in
``unified_planning``, which is not a dependency) and run the driver with
``sys.executable`` on PDDL files (``plan_files``, which the CLI uses so that Fast Downward
reads whatever it supports, whether or not tamprl's parser does) or on PDDL text written to
a temporary directory (``plan``).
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
    """Fast Downward failed for a reason other than proving the task unsolvable.

    ``input_error``: it refused the PDDL (its exit codes for translator, search or driver
    input errors), as opposed to crashing or running out of time or memory.
    """

    def __init__(self, message: str, input_error: bool = False):
        super().__init__(message)
        self.input_error = input_error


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
    """``plan(domain_pddl, problem_pddl)`` on text or ``plan_files(domain_path,
    problem_path)`` on files ``-> Plan | Unsolvable``, via a subprocess.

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
        with tempfile.TemporaryDirectory(prefix="tamprl-fd-") as tmp:
            d = Path(tmp)
            (d / "domain.pddl").write_text(domain_pddl)
            (d / "problem.pddl").write_text(problem_pddl)
            return self._run(d / "domain.pddl", d / "problem.pddl", "the domain and problem text")

    def plan_files(self, domain_path, problem_path) -> Plan | Unsolvable:
        """Plan on PDDL files as they are; Fast Downward's own parser reads them.

        Raises :class:`FastDownwardError` when it fails, with ``input_error`` set when it
        refused the files (its message then names them).
        """
        return self._run(domain_path, problem_path, f"{domain_path} {problem_path}")

    def _run(self, domain_path, problem_path, what: str) -> Plan | Unsolvable:
        script = fast_downward_script()
        paths = [str(Path(p).resolve()) for p in (domain_path, problem_path)]
        with tempfile.TemporaryDirectory(prefix="tamprl-fd-") as tmp:
            d = Path(tmp)
            cmd = [sys.executable, str(script), "--alias", self.alias, "--plan-file", "sas_plan",
                   *self.extra_args, *paths]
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
                if rc in _INPUT_ERRORS:
                    raise FastDownwardError(
                        f"{what}: Fast Downward input error "
                        f"(exit {rc}): {_error_summary(out, proc.stderr)}", input_error=True)
                raise FastDownwardError(f"Fast Downward failure (exit {rc}): {_error_summary(out, proc.stderr)}")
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


_DRIVER_NOISE = re.compile(r"^(INFO|WARNING)\s|^translate exit code|^search exit code|^Driver aborting"
                           r"|^Parsing\.\.\.$|^\[t=")


def _error_summary(stdout: str, stderr: str) -> str:
    """One line from Fast Downward's output: its error lines (the driver's INFO lines and
    exit-code notes dropped), joined with "; ", or the last line when there are none."""
    lines = [ln.strip().lstrip("->").strip() for ln in (stderr + "\n" + stdout).splitlines()]
    lines = [ln for ln in lines if ln]
    keep = [ln for ln in lines if not _DRIVER_NOISE.search(ln)]
    return "; ".join(keep[-6:]) if keep else (lines[-1] if lines else "no output")


def parse_sas_plan(text: str) -> list[str]:
    """Lines ``(op arg ...)``; comments (``; cost = ...``) skipped; names lowercased."""
    acts = []
    for line in text.splitlines():
        line = line.strip()
        if not line or line.startswith(";"):
            continue
        acts.append(" ".join(line.lower().split()))
    return acts

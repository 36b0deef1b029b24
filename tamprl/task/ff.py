"""FF (Hoffmann & Nebel 2001), in process, over a :class:`GroundTask`.

* h_FF: relaxed planning graph built layer by layer from the state (delete lists and
  negative preconditions ignored), then relaxed-plan extraction backwards: each (sub)goal
  at layer i is achieved by the layer-(i-1) operator of least difficulty (sum of its
  precondition levels; ties by operator index), whose add effects are marked true at i
  and i-1. h = number of selected operators + number of violated negative goals (so that
  h = 0 exactly in goal states).
* helpful actions: operators applicable in the state that add a layer-1 (sub)goal of the
  relaxed plan (or delete a violated negative goal).
* enforced hill-climbing: breadth-first search from the current state over helpful
  actions only until a state with strictly smaller h is found; repeat until h = 0.
  As in FF, EHC runs through a goal agenda (Koehler & Hoffmann 2000: goal B before goal A
  when B cannot be reached, relaxed and without deleting A, from the facts not known false
  once A is achieved; "known false" uses h^2 mutexes) and prunes states by added-goal
  deletion (the relaxed plan deletes a goal the last operator just achieved).
* EHC has a budget of evaluated states (unlike FF's, which never gives up: a plateau
  search on 30- to 49-block blocksworld can run for minutes, see ``ehc_budget``).
* if EHC gets stuck or runs out of budget, complete greedy best-first search on h_FF from
  the initial state: lazy, with preferred operators (the relaxed plan's operators that
  are applicable), as Fast Downward's ``lazy_greedy`` (see ``gbfs`` in _ffcore.c for why),
  duplicate detection, dead ends with h = inf pruned, which is safe because the
  relaxation over-approximates reachability. If it exhausts the space the task is
  :class:`Unsolvable`.

Everything is ordered by fact / operator index, so plans are deterministic.

Two engines implement exactly the same algorithm (tests check they return the same
plans): the C core ``tamprl.task._ffcore`` (built by ``setup.py``) and the pure-Python
reference below. Why C: a pure-Python h_FF costs ~1 ms per state on 20-block
blocksworld (~840 operators) and FF evaluates hundreds to thousands of states there,
against a 50 ms budget for ground + search; bitset tricks in Python or numpy do not fix
the per-operator interpreter overhead of the counter-based graph, and no installed
library offers a fast, in-process h_FF over our grounded representation (Fast Downward
runs as a subprocess at ~0.2 s per call). The C core is plain C (CPython API only, no other
dependencies); the Python engine is the fallback when the extension is not built.
"""

from __future__ import annotations

import heapq
import operator
import os
import warnings
from array import array
from collections import deque

from .grounded import GroundTask, Plan, Unsolvable

try:  # built by `pip install -e .` (setup.py); absent in a source tree without a build
    from . import _ffcore  # type: ignore[attr-defined]
except ImportError:  # pragma: no cover - exercised when the extension is not built
    _ffcore = None

__all__ = ["FFPlanner", "HAVE_C_CORE"]

HAVE_C_CORE = _ffcore is not None
INF = float("inf")

_SEARCH_NAMES = {1: "ehc", 2: "gbfs"}
_EHC_ENDS = {0: "", 3: "stuck", 5: "budget"}
MAX_AGENDA_GOALS = 256  # as in _ffcore.c: beyond this the agenda is one stage
PREFERRED_BOOST = 1000  # as in _ffcore.c (Fast Downward's lazy_greedy default)
# EHC's default budget, in operator visits: EHC may evaluate EHC_WORK // (number of
# operators) states, since one h_FF evaluation costs about one visit per operator. 2e8 is
# ~2 s of C core on an idle x86-64 core, whatever the size: EHC keeps its short plans
# wherever it finishes within that, and larger plateaus go to best-first search, which
# solves 49-block blocksworld in about a second (tools/bench_task_planner.py, the tail).
EHC_WORK = 2 * 10**8


class FFPlanner:
    """FF planner. ``engine``: "auto" (C if built), "c", or "python".

    ``mode``: "ehc+gbfs" (FF's default), "gbfs" (best-first only), or "ehc" (no fallback;
    returns ``Unsolvable("ehc failed")`` when stuck, which is *not* a proof).
    The environment variable ``TAMPRL_FF_ENGINE`` overrides "auto".

    ``achievers``: how relaxed-plan extraction breaks ties between achievers of equal
    difficulty. "cover" (default) takes the one adding the most other open goals of the
    layer, "first" the lowest index (FF as published). Why "cover": with "first" a shared
    subgoal (an empty gripper) gets charged to a detour, and on the 2D pick-place domain
    EHC then moves an object to a wrong target and back (9 actions for 2 objects, where
    "cover" and Fast Downward take 6). Gripper, logistics and zenotravel plans are the
    same; on blocksworld "cover" plans are ~9% longer (10 to 20 blocks) and EHC hands over
    to best-first search more often from 25 blocks (tools/bench_task_planner.py). Best-first
    search always takes "first": "cover" guides it badly on blocksworld (12x the
    evaluations at 15 blocks, minutes at 30).

    ``ehc_budget``: the most states EHC may evaluate before it hands over to best-first
    search: "auto" (EHC_WORK // number of operators, about 2 s of search), an int, or None
    (no limit: FF as published). ``Plan.stats`` says what EHC did: ``ehc_evaluated`` and ``ehc_end``
    ("" when EHC solved the task, "stuck" or "budget" when best-first search took over).
    """

    name = "ff"

    def __init__(self, engine: str = "auto", mode: str = "ehc+gbfs", achievers: str = "cover",
                 ehc_budget: int | str | None = "auto"):
        if engine == "auto":
            engine = os.environ.get("TAMPRL_FF_ENGINE", "c" if HAVE_C_CORE else "python")
            if not HAVE_C_CORE and "TAMPRL_FF_ENGINE" not in os.environ:
                # Silent, this cost the 5-object runs started from a git worktree (no
                # build there) 11x the task planning time (README, "Task planner").
                warnings.warn("the FF C core tamprl.task._ffcore is not built, so FF runs its Python engine, "
                              "about 10x slower: run `pip install -e .` in this source tree (or copy the built "
                              "_ffcore*.so into tamprl/task/), or set TAMPRL_FF_ENGINE=python to choose it",
                              RuntimeWarning, stacklevel=2)
        if engine not in ("c", "python"):
            raise ValueError(f"unknown FF engine {engine!r} (choose 'auto', 'c' or 'python')")
        if engine == "c" and not HAVE_C_CORE:
            raise RuntimeError(
                "the FF C core tamprl.task._ffcore is not built; run `pip install -e .`"
            )
        if mode not in ("ehc+gbfs", "gbfs", "ehc"):
            raise ValueError(f"unknown FF mode {mode!r}")
        if achievers not in ("cover", "first"):
            raise ValueError(f"unknown achiever tie-break {achievers!r} (choose 'cover' or 'first')")
        if not (ehc_budget in ("auto", None) or (type(ehc_budget) is int and ehc_budget >= 0)):
            raise ValueError(f"ehc_budget must be 'auto', None or an int >= 0, not {ehc_budget!r}")
        self.engine = engine
        self.mode = mode
        self.cover = achievers == "cover"
        self.ehc_budget = ehc_budget

    def budget(self, task: GroundTask) -> int:
        """The most states EHC may evaluate on ``task`` (-1: no limit)."""
        if self.ehc_budget == "auto":
            return EHC_WORK // max(1, len(task.operators))
        return -1 if self.ehc_budget is None else self.ehc_budget

    def plan(self, task: GroundTask) -> Plan | Unsolvable:
        mode = {"ehc+gbfs": 0, "gbfs": 1, "ehc": 2}[self.mode]
        if self.engine == "c":
            return _plan_c(task, mode | (16 if self.cover else 0), self.budget(task))
        return _PySearch(task, self.cover, self.budget(task)).run(mode)


# --------------------------------------------------------------------------- C engine


def _csr(lists) -> tuple[array, array]:
    # the C core does not depend on the order of facts within an operator
    off = array("i", [0])
    idx = array("i")
    for s in lists:
        idx.extend(s)
        off.append(len(idx))
    return off, idx


def _plan_c(task: GroundTask, mode: int, ehc_budget: int) -> Plan | Unsolvable:
    ops = task.operators
    cached = task.__dict__.get("_ff_csr")  # set by grounding.ground()
    if (cached is not None and len(cached[0]) == len(ops)
            and all(map(operator.is_, cached[0], ops))):
        po, pi, no, ni, ao, ai, do, di = cached[1]
    else:
        po, pi = _csr([o.pre_pos for o in ops])
        no, ni = _csr([o.pre_neg for o in ops])
        ao, ai = _csr([o.add for o in ops])
        do, di = _csr([o.delete for o in ops])
    status, plan, expanded, evaluated, search, ehc_evaluated, ehc_end = _ffcore.plan(
        len(task.facts), po, pi, no, ni, ao, ai, do, di,
        array("i", sorted(task.init)), array("i", sorted(task.goal_pos)),
        array("i", sorted(task.goal_neg)), mode, ehc_budget,
    )
    return _result(task, status, plan, expanded, evaluated, search, ehc_evaluated, ehc_end)


def _result(task, status, plan, expanded, evaluated, search, ehc_evaluated=0, ehc_end=0):
    if status == 0:
        return Plan([task.operators[i].name for i in plan], expanded, evaluated,
                    _SEARCH_NAMES.get(search, ""),
                    {"ehc_evaluated": ehc_evaluated, "ehc_end": _EHC_ENDS[ehc_end]})
    if status == 1:
        return Unsolvable("initial state is a dead end (goal relaxed-unreachable)")
    if status == 2:
        return Unsolvable(f"best-first search exhausted the state space ({expanded} states expanded)")
    if status == 3:
        return Unsolvable("enforced hill-climbing failed (no fallback requested; not a proof)")
    if status == 5:
        return Unsolvable(f"enforced hill-climbing gave up after {ehc_evaluated} evaluated states "
                          "(its budget; no fallback requested; not a proof)")
    raise MemoryError("FF search ran out of memory")


# --------------------------------------------------------------------------- Python engine


class _PySearch:
    """The reference engine: same algorithm as _ffcore.c, states as Python int bitsets."""

    def __init__(self, task: GroundTask, cover: bool, ehc_budget: int):
        self.cover = cover
        self.ehc_budget = ehc_budget
        self.ehc_limit = INF
        self.rp0: list[int] = []
        self.nf = nf = len(task.facts)
        ops = task.operators
        self.no = len(ops)
        self.pre = [sorted(o.pre_pos) for o in ops]
        self.add = [sorted(o.add) for o in ops]
        self.pre_mask = [_mask(o.pre_pos) for o in ops]
        self.neg_mask = [_mask(o.pre_neg) for o in ops]
        self.add_mask = [_mask(o.add) for o in ops]
        self.keep_mask = [~_mask(o.delete) for o in ops]
        self.pre_of: list[list[int]] = [[] for _ in range(nf)]
        self.add_of: list[list[int]] = [[] for _ in range(nf)]
        for i, o in enumerate(ops):
            for f in self.pre[i]:
                self.pre_of[f].append(i)
            for f in self.add[i]:
                self.add_of[f].append(i)
        self.zero_pre = [i for i in range(self.no) if not self.pre[i]]
        self.goal = sorted(task.goal_pos)
        self.gneg = sorted(task.goal_neg)
        self.goal_mask = _mask(task.goal_pos)
        self.gneg_mask = _mask(task.goal_neg)
        self.is_goal = [False] * nf
        for g in self.goal:
            self.is_goal[g] = True
        self.init = _mask(task.init)
        self.task = task
        self.expanded = 0
        self.evaluated = 0

    def applicable(self, s: int) -> list[int]:
        pm, nm = self.pre_mask, self.neg_mask
        return [o for o in range(self.no) if s & pm[o] == pm[o] and not s & nm[o]]

    def set_goals(self, goal, gneg) -> None:
        self.goal = list(goal)
        self.gneg_mask = _mask(gneg)
        self.is_goal = [False] * self.nf
        for g in self.goal:
            self.is_goal[g] = True

    def h(self, s: int, want_helpful: bool, via: int = -1):
        """(h, helpful ops) with h = None for a relaxed dead end, or for a state pruned by
        added-goal deletion (``via``: the operator that led to ``s``, in EHC only).
        Leaves the relaxed plan's operators at layer 0 in ``self.rp0``."""
        self.evaluated += 1
        nf = self.nf
        level = [-1] * nf
        cur = []
        x = s
        while x:
            low = x & -x
            f = low.bit_length() - 1
            cur.append(f)
            level[f] = 0
            x ^= low
        count = [len(p) for p in self.pre]
        op_level = [-1] * self.no
        diff = [0] * self.no
        goals_left = sum(1 for g in self.goal if level[g] != 0)
        ops_now = list(self.zero_pre)
        pre_of = self.pre_of
        for f in cur:
            for o in pre_of[f]:
                count[o] -= 1
                if count[o] == 0:
                    ops_now.append(o)
        lvl = 0
        is_goal = self.is_goal
        while goals_left > 0:
            if not ops_now:
                return None, []
            nxt = []
            for o in ops_now:
                op_level[o] = lvl
                diff[o] = sum(level[p] for p in self.pre[o])
                for a in self.add[o]:
                    if level[a] < 0:
                        level[a] = lvl + 1
                        nxt.append(a)
                        if is_goal[a]:
                            goals_left -= 1
            lvl += 1
            ops_now = []
            for f in nxt:
                for o in pre_of[f]:
                    count[o] -= 1
                    if count[o] == 0:
                        ops_now.append(o)
        # relaxed plan extraction
        m = max((level[g] for g in self.goal), default=0)
        G: list[list[int]] = [[] for _ in range(m + 1)]
        in_g = [False] * nf
        for g in self.goal:
            if level[g] > 0 and not in_g[g]:
                in_g[g] = True
                G[level[g]].append(g)
        mark = [0] * nf
        h = 0
        rp0 = self.rp0 = []
        for i in range(m, 0, -1):
            for g in sorted(G[i]):
                if mark[g] == i or mark[g] == i + 1:
                    continue
                # least difficulty first; among equals, the achiever that also adds the
                # most other open goals of this layer (else an arbitrary first achiever
                # of a shared subgoal inflates h and EHC takes detours)
                best, best_d, best_c = -1, 0, -1
                for o in self.add_of[g]:
                    if op_level[o] != i - 1 or (best >= 0 and diff[o] > best_d):
                        continue
                    if not self.cover and best >= 0 and diff[o] == best_d:
                        continue
                    c = 0
                    if self.cover:
                        for a in self.add[o]:
                            if in_g[a] and level[a] == i and mark[a] != i and mark[a] != i + 1:
                                c += 1
                    if best < 0 or diff[o] < best_d or c > best_c:
                        best, best_d, best_c = o, diff[o], c
                h += 1
                if i == 1:
                    rp0.append(best)
                for p in self.pre[best]:
                    if level[p] != 0 and mark[p] != i and not in_g[p]:
                        in_g[p] = True
                        G[level[p]].append(p)
                for a in self.add[best]:
                    mark[a] = i
                if via >= 0:  # added goal deletion (FF): the relaxed plan undoes a new goal
                    dm = ~self.keep_mask[best]
                    for f in self.add[via]:
                        if is_goal[f] and dm >> f & 1:
                            return None, []
        violated = s & self.gneg_mask
        if violated:
            h += bin(violated).count("1")
        helpful: list[int] = []
        if want_helpful and h > 0:
            g1 = 0
            if m >= 1:
                for f in G[1]:
                    g1 |= 1 << f
            target_del = violated
            pm, nm, am, km = self.pre_mask, self.neg_mask, self.add_mask, self.keep_mask
            for o in range(self.no):
                if s & pm[o] == pm[o] and not s & nm[o]:
                    if am[o] & g1 or (target_del and target_del & ~km[o]):
                        helpful.append(o)
        return h, helpful

    def apply(self, s: int, o: int) -> int:
        return (s & self.keep_mask[o]) | self.add_mask[o]

    def run(self, mode: int):
        h0, help0 = self.h(self.init, mode != 1)
        if h0 is None:
            return _result(self.task, 1, [], 0, self.evaluated, 0)
        if h0 == 0:
            return _result(self.task, 0, [], 0, self.evaluated, 1)
        ehc_evaluated = ehc_end = 0
        if mode != 1:
            start = self.evaluated
            self.ehc_limit = INF if self.ehc_budget < 0 else start + self.ehc_budget
            plan, ehc_end = self.ehc_agenda()
            ehc_evaluated = self.evaluated - start
            if plan is not None:
                return _result(self.task, 0, plan, self.expanded, self.evaluated, 1, ehc_evaluated)
            if mode == 2:
                return _result(self.task, ehc_end, [], self.expanded, self.evaluated, 1, ehc_evaluated, ehc_end)
        return self.gbfs(ehc_evaluated, ehc_end)

    def ehc_agenda(self):
        """EHC through the goal agenda: (plan, 0), or (None, 3) when EHC gets stuck, (None, 5)
        when it runs out of budget."""
        full_goal, full_gneg = self.goal, self.gneg
        ng = len(full_goal)
        rank = self.goal_agenda() if ng <= MAX_AGENDA_GOALS else [0] * ng
        cur = self.init
        plan: list[int] = []
        r = -1
        end = 0
        while True:
            later = [x for x in rank if x > r]
            nr = min(later) if later else -1
            if nr < 0:
                self.set_goals(full_goal, full_gneg)
                last = True
            else:
                more = any(x > nr for x in rank)
                self.set_goals([g for g, x in zip(full_goal, rank) if x <= nr],
                               full_gneg if not more else ())
                last = not more
            hs, helpful = self.h(cur, True)
            if hs is None:
                end = 3
            elif hs > 0:
                res = self.ehc(cur, hs, helpful)
                if isinstance(res, int):
                    end = res
                else:
                    cur, seg = res
                    plan.extend(seg)
            if end or last:
                break
            r = nr
        self.set_goals(full_goal, full_gneg)
        return (None, end) if end else (plan, 0)

    def goal_agenda(self) -> list[int]:
        """Same orderings as goal_agenda() in _ffcore.c (see there for the definition)."""
        nf, no = self.nf, self.no
        init = self.init
        R = [init if init >> f & 1 else 0 for f in range(nf)]
        changed = True
        while changed:  # h^2 pair reachability, naive fixpoint
            changed = False
            for o in range(no):
                if self.pre[o]:
                    ro = -1
                    for p in self.pre[o]:
                        ro &= R[p]
                    if any(not ro >> p & 1 for p in self.pre[o]):
                        continue
                else:
                    ro = 0
                    for f in range(nf):
                        if R[f] >> f & 1:
                            ro |= 1 << f
                keep = ro & self.keep_mask[o]
                am = self.add_mask[o]
                new = keep | am
                for a in self.add[o]:
                    if R[a] | new != R[a]:
                        R[a] |= new
                        changed = True
                x = keep
                while x:
                    low = x & -x
                    r = low.bit_length() - 1
                    x ^= low
                    if R[r] & am != am:
                        R[r] |= am
                        changed = True
        diag = 0
        for f in range(nf):
            if R[f] >> f & 1:
                diag |= 1 << f
        goals = self.goal
        ng = len(goals)
        before = [[False] * ng for _ in range(ng)]
        for i, a in enumerate(goals):
            common = None
            for o in self.add_of[a]:
                dm = ~self.keep_mask[o]
                common = dm if common is None else common & dm
            S = (diag & R[a] & ~(common or 0)) | (1 << a)
            for j, b in enumerate(goals):
                if j != i and not self.reachable_without(S & ~(1 << b), b, a):
                    before[j][i] = True
        for k in range(ng):
            for i in range(ng):
                if before[i][k]:
                    for j in range(ng):
                        if before[k][j]:
                            before[i][j] = True
        return [sum(1 for j in range(ng) if j != i and before[j][i] and not before[i][j])
                for i in range(ng)]

    def reachable_without(self, S: int, b: int, a: int) -> bool:
        reached = S
        ops = [o for o in range(self.no) if self.keep_mask[o] >> a & 1]
        changed = True
        while changed and not reached >> b & 1:
            changed = False
            for o in ops:
                pm = self.pre_mask[o]
                if reached & pm == pm and self.add_mask[o] & ~reached:
                    reached |= self.add_mask[o]
                    changed = True
        return bool(reached >> b & 1)

    def ehc(self, s: int, hs: int, helpful: list[int]):
        """EHC from s to h = 0 for the current goals: (final state, ops), or 3 when stuck,
        5 when out of budget (as ehc() in _ffcore.c)."""
        plan: list[int] = []
        while hs > 0:
            parent = {s: None}
            queue = deque([(s, helpful)])
            found = None
            while queue and found is None:
                u, hu_help = queue.popleft()
                self.expanded += 1
                for o in hu_help:
                    v = self.apply(u, o)
                    if v in parent:
                        continue
                    parent[v] = (u, o)
                    if self.evaluated >= self.ehc_limit:
                        return 5
                    hv, help_v = self.h(v, True, o)
                    if hv is None:
                        continue
                    if hv < hs:
                        found = (v, hv, help_v)
                        break
                    queue.append((v, help_v))
            if found is None:
                return 3
            v, hs, helpful = found
            seg = []
            x = v
            while parent[x] is not None:
                x, o = parent[x]
                seg.append(o)
            plan.extend(reversed(seg))
            s = v
        return s, plan

    def gbfs(self, ehc_evaluated: int, ehc_end: int):
        """Lazy GBFS with preferred operators, as gbfs() in _ffcore.c (see there)."""
        self.cover = False  # "first" achievers: see FFPlanner
        parent: dict[int, tuple[int, int] | None] = {}
        open_lists: list[list] = [[], []]  # all successors; via preferred operators
        used = [0, 0]
        seq = 0
        best_h = None
        entry = None  # (h, seq, parent state, operator); None: the initial state
        while True:
            if entry is None:
                v = self.init
                parent[v] = None
            else:
                u, o = entry[2], entry[3]
                v = self.apply(u, o)
                if v in parent:
                    v = None
                else:
                    parent[v] = (u, o)
            if v is not None:
                h, _ = self.h(v, False)
                if h == 0:
                    plan = []
                    x = v
                    while parent[x] is not None:
                        x, op = parent[x]
                        plan.append(op)
                    plan.reverse()
                    return _result(self.task, 0, plan, self.expanded, self.evaluated, 2,
                                   ehc_evaluated, ehc_end)
                if h is not None:
                    self.expanded += 1
                    if best_h is not None and h < best_h:
                        used[1] -= PREFERRED_BOOST
                    if best_h is None or h < best_h:
                        best_h = h
                    preferred = set(self.rp0)
                    for o in self.applicable(v):
                        item = (h, seq, v, o)
                        seq += 1
                        heapq.heappush(open_lists[0], item)
                        if o in preferred:
                            heapq.heappush(open_lists[1], item)
            q = -1
            for i in (0, 1):
                if open_lists[i] and (q < 0 or used[i] < used[q]):
                    q = i
            if q < 0:
                return _result(self.task, 2, [], self.expanded, self.evaluated, 2,
                               ehc_evaluated, ehc_end)
            used[q] += 1
            entry = heapq.heappop(open_lists[q])


def _mask(facts) -> int:
    m = 0
    for f in facts:
        m |= 1 << f
    return m

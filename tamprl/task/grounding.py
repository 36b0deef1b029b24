"""Lifted PDDL (``pddl_parser.Domain`` + ``Problem``) -> :class:`GroundTask`.

Three kinds of pruning keep the grounded task small:

* static pruning: predicates that no action adds or deletes are fixed by the initial
  state; static preconditions (and ``=`` / ``not =``) are evaluated while parameters are
  bound, and parameters are bound in an order that lets them be checked as early as
  possible. A parameter constrained by a static atom whose other arguments are already
  bound draws its candidates from an index of the static facts instead of from its type.
* types: a parameter of type ``t`` ranges over the objects of ``t`` and its subtypes (of
  any member, for ``(either t1 t2 ...)``).
* relaxed reachability: operators whose preconditions cannot all become true under the
  delete relaxation (negative preconditions ignored), and facts only they add, are dropped.

Fact and operator order is deterministic (sorted init, declaration order of actions and
objects), so planners that break ties by index give the same plan in every process.
"""

from __future__ import annotations

import gc
from array import array
from bisect import bisect_right
from itertools import accumulate, chain
from operator import attrgetter

from .grounded import GroundOperator, GroundTask
from .pddl_parser import Atom, Domain, Problem, TypeName, type_members

try:  # the C core of the FF planner also does the integer part of grounding
    from . import _ffcore  # type: ignore[attr-defined]
except ImportError:  # pragma: no cover - exercised when the extension is not built
    _ffcore = None

__all__ = ["ground", "GroundingStats"]


class GroundingStats:
    """Counts for reports/benchmarks: ops generated, kept after reachability, facts."""

    def __init__(self):
        self.generated = 0
        self.reachable_ops = 0
        self.facts = 0

    def __repr__(self):
        return f"GroundingStats(generated={self.generated}, reachable_ops={self.reachable_ops}, facts={self.facts})"


def _compile_atoms(action, fluent, slot, base, arity, oi, N):
    """A function binding -> (pre ids, neg ids, add ids, del ids) for ``action``: one
    compiled expression per atom, ``base + sum_k index(arg_k) * N**k``, over the object
    indices of the binding (a tuple of object names)."""
    n = len(action.parameters)

    def expr(atom) -> str:
        pred, args = atom
        const = base[pred]
        terms = []
        m = 1
        for a in args:
            if a.startswith("?"):
                terms.append(f"x{slot[a]}" if m == 1 else f"x{slot[a]}*{m}")
            else:
                const += oi[a] * m
            m *= N
        return "+".join([str(const)] + terms)

    def tup(atoms) -> str:
        es = [expr(a) for a in atoms]
        return "(" + "".join(e + "," for e in es) + ")"

    pre = tup([a for a in action.pre_pos if a[0] in fluent])
    neg = tup([a for a in action.pre_neg if a[0] in fluent])
    add = tup(action.add)
    dele = tup(action.delete)
    unpack = "".join(f"x{i}=oi[b[{i}]]\n    " for i in range(n))
    src = f"def _atoms(b, oi=oi):\n    {unpack}return ({pre}, {neg}, {add}, {dele})\n"
    env: dict = {"oi": oi}
    exec(src, env)  # noqa: S102 - generated from the parsed domain: integers and names only
    return env["_atoms"]


def _new_op(name, pre, neg, add, dele) -> GroundOperator:
    # GroundOperator is a frozen dataclass; its generated __init__ costs ~2.6 us here
    # (object.__setattr__ per field), a measurable share of grounding 840 operators.
    # Filling __dict__ directly gives the same object.
    op = _object_new(GroundOperator)
    d = op.__dict__
    d["name"] = name
    d["pre_pos"] = pre
    d["pre_neg"] = neg
    d["add"] = add
    d["delete"] = dele
    d["cost"] = 1
    return op


_object_new = object.__new__
_EMPTY: frozenset[int] = frozenset()


def _reach_c(raw_ops, init_ids, heads, id_str):
    """Relaxed reachability, fact numbering and operator construction, with the integer
    work done by the C core (same result as _reach_py)."""
    reached, init_dense, kept, pre, neg, add, dele, bufs = _ffcore.ground_reach(
        raw_ops, init_ids, _EMPTY)
    facts = [id_str(f) for f in reached]
    operators: list[GroundOperator] = []
    append = operators.append
    new_op = _new_op
    for i, p, n, a, d in zip(kept, pre, neg, add, dele):
        hi, b = raw_ops[i][:2]
        append(new_op(heads[hi] + " " + " ".join(b) + ")" if b else heads[hi] + ")", p, n, a, d))
    csr = []
    for buf in bufs:
        arr = array("i")
        arr.frombytes(buf)
        csr.append(arr)
    csr.append(init_dense)
    return facts, operators, csr


def _reach_py(raw_ops, init_ids, heads, id_str):
    """Pure-Python fallback of _reach_c: relaxed reachability (counter-based; negative
    preconditions ignored) numbers the facts in the order they are reached; unreachable
    operators are dropped, and so are operators whose negative preconditions meet their
    preconditions; never-reached negative preconditions and deletes are dropped, adds are
    removed from deletes."""
    reached: dict[int, int] = {}
    for f in init_ids:
        if f not in reached:
            reached[f] = len(reached)
    waiting: dict[int, list[int]] = {}
    count = []
    queue: list[int] = []
    for i, op in enumerate(raw_ops):
        c = 0
        for f in op[2]:
            if f not in reached:
                w = waiting.get(f)
                if w is None:
                    waiting[f] = [i]
                    c += 1
                elif w[-1] != i:  # duplicate precondition atoms count once
                    w.append(i)
                    c += 1
        count.append(c)
        if c == 0:
            queue.append(i)
    reachable = [False] * len(raw_ops)
    qi = 0
    while qi < len(queue):
        i = queue[qi]
        qi += 1
        reachable[i] = True
        for f in raw_ops[i][4]:
            if f not in reached:
                reached[f] = len(reached)
                for j in waiting.pop(f, ()):
                    count[j] -= 1
                    if count[j] == 0:
                        queue.append(j)

    facts = [id_str(f) for f in reached]
    init_facts = [facts[reached[f]] for f in init_ids]
    operators: list[GroundOperator] = []
    get = reached.__getitem__
    rget = reached.get
    new_op = _new_op
    for i, (hi, b, pre, neg, add, dele) in enumerate(raw_ops):
        if not reachable[i]:
            continue
        pre_s = frozenset(map(get, pre))
        if neg:
            neg_s = frozenset([x for x in map(rget, neg) if x is not None])
            if neg_s and pre_s & neg_s:
                continue
        else:
            neg_s = _EMPTY
        add_s = frozenset(map(get, add))
        if dele:
            del_s = frozenset([x for x in map(rget, dele) if x is not None])
            if del_s & add_s:
                del_s = del_s - add_s
        else:
            del_s = _EMPTY
        operators.append(new_op(
            heads[hi] + " " + " ".join(b) + ")" if b else heads[hi] + ")",
            pre_s, neg_s, add_s, del_s))
    # CSR arrays for the FF C core (flattened at C speed; see ff._plan_c)
    csr = []
    for field in ("pre_pos", "pre_neg", "add", "delete"):
        sets = list(map(attrgetter(field), operators))
        csr.append(array("i", accumulate(map(len, sets), initial=0)))
        csr.append(array("i", list(chain.from_iterable(sets))))

    return facts, operators, csr, init_facts


def _plan_action(action, fluent: set[str], objs_of_type, static_index, static_true):
    """Decide a parameter binding order and the checks that run after each binding.

    Returns a list of steps ``(slot, candidates_fn, checks)`` where ``candidates_fn(b)``
    yields values for parameter ``slot`` given the partial binding ``b``.
    """
    params = action.parameters
    slot = {v: i for i, (v, _) in enumerate(params)}
    # static constraints: (kind, vars, payload)
    cons = []
    for a in action.pre_pos:
        if a[0] not in fluent:
            cons.append(("pos", a))
    for a in action.pre_neg:
        if a[0] not in fluent:
            cons.append(("neg", a))
    for a, b in action.pre_eq:
        cons.append(("eq", ("=", (a, b))))
    for a, b in action.pre_neq:
        cons.append(("neq", ("=", (a, b))))

    def cvars(c):
        return {t for t in c[1][1] if t.startswith("?")}

    bound: set[str] = set()
    order: list[str] = []
    remaining = [v for v, _ in params]
    while remaining:
        best = None
        best_key = None
        for v in remaining:
            after = bound | {v}
            n_checks = sum(1 for c in cons if v in cvars(c) and cvars(c) <= after)
            n_index = sum(
                1 for c in cons if c[0] == "pos" and v in cvars(c) and cvars(c) <= after
            )
            dom = len(objs_of_type(dict(params)[v]))
            key = (-n_index, -n_checks, dom, slot[v])
            if best_key is None or key < best_key:
                best, best_key = v, key
        order.append(best)
        bound.add(best)
        remaining.remove(best)

    steps = []
    done: set[int] = set()
    bound = set()
    ptype = dict(params)
    for v in order:
        bound.add(v)
        checks = []
        generator = None
        for ci, c in enumerate(cons):
            if ci in done or v not in cvars(c) or not cvars(c) <= bound:
                continue
            done.add(ci)
            kind, (pred, args) = c
            src = tuple(slot[t] if t.startswith("?") else t for t in args)
            if kind == "pos" and generator is None and list(args).count(v) == 1:
                # draw v's candidates from the static facts matching the bound arguments
                k = args.index(v)
                generator = (pred, k, src)
                continue
            checks.append((kind, pred, src))
        steps.append((slot[v], set(objs_of_type(ptype[v])), objs_of_type(ptype[v]), generator, checks))
    # constraints with no variables at all (only constants): evaluate once
    const_ok = True
    for ci, c in enumerate(cons):
        if ci in done or cvars(c):
            continue
        kind, (pred, args) = c
        if kind == "pos":
            const_ok &= (pred, tuple(args)) in static_true
        elif kind == "neg":
            const_ok &= (pred, tuple(args)) not in static_true
        elif kind == "eq":
            const_ok &= args[0] == args[1]
        else:
            const_ok &= args[0] != args[1]
    return steps, const_ok


def ground(domain: Domain, problem: Problem, stats: GroundingStats | None = None) -> GroundTask:
    # grounding allocates thousands of small containers and no reference cycles that
    # matter; the cyclic GC's generation scans would otherwise cost ~20% of the time
    enabled = gc.isenabled()
    gc.disable()
    try:
        return _ground(domain, problem, stats)
    finally:
        if enabled:
            gc.enable()


def _ground(domain: Domain, problem: Problem, stats: GroundingStats | None) -> GroundTask:
    fluent: set[str] = set()
    for a in domain.actions:
        for at in a.add:
            fluent.add(at[0])
        for at in a.delete:
            fluent.add(at[0])

    # objects by type (constants first, then problem objects, declaration order)
    objects: dict[str, str] = dict(domain.constants)
    objects.update(problem.objects)
    subtypes = domain.subtypes()
    _by_type: dict[str, list[str]] = {}

    def objs_of_type(t: TypeName) -> list[str]:
        r = _by_type.get(t)
        if r is None:
            sub = set().union(*(subtypes.get(m, (m,)) for m in type_members(t)))
            r = [o for o, ot in objects.items() if not sub.isdisjoint(type_members(ot))]
            _by_type[t] = r
        return r

    init_sorted = sorted(problem.init)
    static_true = {a for a in init_sorted if a[0] not in fluent}
    # index: (pred, k, other args tuple with None at k) built lazily per (pred, k, mask)
    static_index: dict[tuple, dict[tuple, list[str]]] = {}

    def lookup(pred: str, k: int, src: tuple, binding: list[str]) -> list[str]:
        # positions whose values are known: constants and bound variables (all but k)
        key_pos = tuple(i for i in range(len(src)) if i != k)
        idx = static_index.get((pred, k))
        if idx is None:
            idx = {}
            for p, args in init_sorted:
                if p == pred:
                    idx.setdefault(tuple(args[i] for i in key_pos), []).append(args[k])
            static_index[(pred, k)] = idx
        key = tuple(binding[src[i]] if src[i].__class__ is int else src[i] for i in key_pos)
        return idx.get(key, ())

    # ---- dense integer atom ids: id = base[pred] + sum_k index(arg_k) * N**k, so every
    # ground atom of an operator is one arithmetic expression (compiled per action below)
    # instead of a formatted string; strings are made only for the facts that survive.
    oi: dict[str, int] = {}
    for o in objects:
        oi[o] = len(oi)
    for _p, args in init_sorted:
        for o in args:
            if o not in oi:
                oi[o] = len(oi)
    for a in domain.actions:
        for at in a.pre_pos + a.pre_neg + a.add + a.delete:
            for o in at[1]:
                if not o.startswith("?") and o not in oi:
                    oi[o] = len(oi)
    obj_names = list(oi)
    N = max(1, len(oi))
    arity: dict[str, int] = {}
    for p, args in init_sorted:
        arity.setdefault(p, len(args))
    for a in domain.actions:
        for at in a.pre_pos + a.pre_neg + a.add + a.delete:
            arity.setdefault(at[0], len(at[1]))
    base: dict[str, int] = {}
    pred_ranges: list[tuple[int, str, int]] = []
    nxt = 0
    for p in sorted(fluent):
        if p not in arity:
            continue
        base[p] = nxt
        pred_ranges.append((nxt, p, arity[p]))
        nxt += N ** arity[p]

    def atom_id(p: str, args) -> int | None:
        b = base.get(p)
        if b is None or len(args) != arity[p]:
            return None
        m = 1
        for o in args:
            b += oi[o] * m
            m *= N
        return b

    raw_ops: list[tuple] = []  # (action index, binding, pre ids, neg ids, add ids, del ids)
    heads: list[str] = []
    for ai, action in enumerate(domain.actions):
        steps, const_ok = _plan_action(action, fluent, objs_of_type, static_index, static_true)
        if not const_ok:
            continue
        slot = {v: i for i, (v, _) in enumerate(action.parameters)}
        atoms_of = _compile_atoms(action, fluent, slot, base, arity, oi, N)
        heads.append("(" + action.name)
        hi = len(heads) - 1
        n = len(action.parameters)
        binding: list[str] = [""] * n
        nsteps = len(steps)
        append = raw_ops.append

        def rec(depth: int):
            if depth == nsteps:
                b = tuple(binding)
                append((hi, b) + atoms_of(b))
                return
            sl, typeset, typelist, gen, checks = steps[depth]
            if gen is not None:
                cands = [c for c in lookup(gen[0], gen[1], gen[2], binding) if c in typeset]
            else:
                cands = typelist
            for val in cands:
                binding[sl] = val
                ok = True
                for kind, pred, src in checks:
                    vals = tuple(binding[s] if s.__class__ is int else s for s in src)
                    if kind == "eq":
                        if vals[0] != vals[1]:
                            ok = False
                            break
                    elif kind == "neq":
                        if vals[0] == vals[1]:
                            ok = False
                            break
                    elif kind == "pos":
                        if (pred, vals) not in static_true:
                            ok = False
                            break
                    elif (pred, vals) in static_true:  # neg
                        ok = False
                        break
                if ok:
                    rec(depth + 1)

        rec(0)

    init_ids: list[int] = []
    for p, args in init_sorted:
        if p in fluent:
            f = atom_id(p, args)
            if f is not None:
                init_ids.append(f)
    starts = [r[0] for r in pred_ranges]

    def id_str(fid: int) -> str:
        k = bisect_right(starts, fid) - 1
        b0, p, ar = pred_ranges[k]
        x = fid - b0
        parts = ["(" + p]
        for _ in range(ar):
            x, r = divmod(x, N)
            parts.append(obj_names[r])
        return " ".join(parts) + ")"

    if _ffcore is not None:
        facts, operators, csr = _reach_c(raw_ops, init_ids, heads, id_str)
        init_facts = [facts[k] for k in csr.pop()]
    else:
        facts, operators, csr, init_facts = _reach_py(raw_ops, init_ids, heads, id_str)
    index = {f: i for i, f in enumerate(facts)}

    def fact_str(a: Atom) -> str:
        return "(" + " ".join((a[0],) + tuple(a[1])) + ")"

    goal_pos: set[int] = set()
    goal_neg: set[int] = set()
    for a in problem.goal_pos:
        f = fact_str(a)
        if a[0] not in fluent and (a[0], tuple(a[1])) in static_true:
            continue  # statically true
        if f not in index:  # statically false or unreachable: keep it as an unachievable fact
            index[f] = len(facts)
            facts.append(f)
        goal_pos.add(index[f])
    for a in problem.goal_neg:
        f = fact_str(a)
        if a[0] not in fluent:
            if (a[0], tuple(a[1])) not in static_true:
                continue  # statically false: the negative goal always holds
            # statically true: an always-true fact that must be false -> unsolvable
            if f not in index:
                index[f] = len(facts)
                facts.append(f)
            init_facts.append(f)
            goal_neg.add(index[f])
            continue
        if f in index:
            goal_neg.add(index[f])
    init = frozenset(index[f] for f in init_facts)
    if stats is not None:
        stats.generated = len(raw_ops)
        stats.reachable_ops = len(operators)
        stats.facts = len(facts)
    task = GroundTask(
        facts=facts,
        init=init,
        goal_pos=frozenset(goal_pos),
        operators=operators,
        goal_neg=frozenset(goal_neg),
        name=problem.name,
    )
    # ff.py uses these instead of re-deriving them from the operators, after checking
    # that task.operators still holds exactly these operator objects
    task.__dict__["_ff_csr"] = (tuple(operators), tuple(csr))
    return task


def preconditions_hold(domain: Domain, name: str, args: tuple[str, ...], state: set) -> bool:
    """Whether the lifted action ``name`` applied to ``args`` is applicable in ``state``
    (a set of ``(predicate, args)`` atoms): the execution monitor's symbolic test, for
    any domain whose PDDL names its objects as constants."""
    schema = next((a for a in domain.actions if a.name == name), None)
    if schema is None or len(args) != len(schema.parameters):
        return False
    sub = {p: v for (p, _), v in zip(schema.parameters, args)}

    def bind(atom):
        return atom[0], tuple(sub.get(x, x) for x in atom[1])

    return all(bind(a) in state for a in schema.pre_pos) and not any(bind(a) in state for a in schema.pre_neg)


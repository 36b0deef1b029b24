"""Lifted PDDL (``pddl_parser.Domain`` + ``Problem``) -> :class:`GroundTask`.

Three kinds of pruning keep the grounded task small:

* static pruning: predicates that no action adds or deletes are fixed by the initial
  state; static preconditions (and ``=`` / ``not =``) are evaluated while parameters are
  bound, and parameters are bound in an order that lets them be checked as early as
  possible. A parameter constrained by a static atom whose other arguments are already
  bound draws its candidates from an index of the static facts instead of from its type.
* types: a parameter of type ``t`` ranges over the objects of ``t`` and its subtypes.
* relaxed reachability: operators whose preconditions cannot all become true under the
  delete relaxation (negative preconditions ignored), and facts only they add, are dropped.

Fact and operator order is deterministic (sorted init, declaration order of actions and
objects), so planners that break ties by index give the same plan in every process.
"""

from __future__ import annotations

from operator import itemgetter

from .grounded import GroundOperator, GroundTask
from .pddl_parser import Atom, Domain, Problem

__all__ = ["ground", "GroundingStats"]


class GroundingStats:
    """Counts for reports/benchmarks: ops generated, kept after reachability, facts."""

    def __init__(self):
        self.generated = 0
        self.reachable_ops = 0
        self.facts = 0

    def __repr__(self):
        return f"GroundingStats(generated={self.generated}, reachable_ops={self.reachable_ops}, facts={self.facts})"


def _fmt(atom: Atom, slot: dict[str, int]):
    """(template, getter): ``template % getter(binding)`` builds the fact string.

    Constants are baked into the template; ``getter`` is an ``itemgetter`` over the
    binding (C speed), returning a tuple; ``None`` for atoms without variables.
    """
    pred, args = atom
    parts = ["(" + pred]
    slots = []
    for a in args:
        if a.startswith("?"):
            parts.append("%s")
            slots.append(slot[a])
        else:
            parts.append(a.replace("%", "%%"))
    template = " ".join(parts) + ")"
    if not slots:
        return template % (), None
    if len(slots) == 1:
        i = slots[0]
        return template, lambda b, i=i: (b[i],)
    return template, itemgetter(*slots)


def _inst_all(templates, b) -> tuple[str, ...]:
    return tuple(t if g is None else t % g(b) for t, g in templates)


def _new_op(name, pre, neg, add, dele) -> GroundOperator:
    # GroundOperator is a frozen dataclass; its generated __init__ costs ~2.6 us here
    # (object.__setattr__ per field), a measurable share of grounding 840 operators.
    # Filling __dict__ directly gives the same object.
    op = _object_new(GroundOperator)
    op.__dict__.update(name=name, pre_pos=pre, pre_neg=neg, add=add, delete=dele, cost=1)
    return op


_object_new = object.__new__
_EMPTY: frozenset[int] = frozenset()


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

    def objs_of_type(t: str) -> list[str]:
        r = _by_type.get(t)
        if r is None:
            sub = subtypes.get(t, frozenset((t,)))
            r = [o for o, ot in objects.items() if ot in sub]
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

    raw_ops: list[tuple[str, tuple, tuple, tuple, tuple]] = []
    for action in domain.actions:
        steps, const_ok = _plan_action(action, fluent, objs_of_type, static_index, static_true)
        if not const_ok:
            continue
        slot = {v: i for i, (v, _) in enumerate(action.parameters)}
        pre_t = [_fmt(a, slot) for a in action.pre_pos if a[0] in fluent]
        neg_t = [_fmt(a, slot) for a in action.pre_neg if a[0] in fluent]
        add_t = [_fmt(a, slot) for a in action.add]
        del_t = [_fmt(a, slot) for a in action.delete]
        head = "(" + action.name
        n = len(action.parameters)
        binding: list[str] = [""] * n
        nsteps = len(steps)

        def emit():
            b = binding
            raw_ops.append((
                head + " " + " ".join(b) + ")" if b else head + ")",
                _inst_all(pre_t, b),
                _inst_all(neg_t, b),
                _inst_all(add_t, b),
                _inst_all(del_t, b),
            ))

        def rec(depth: int):
            if depth == nsteps:
                emit()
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

    # ---- relaxed reachability (counter-based; negative preconditions ignored)
    init_facts = []
    for p, args in init_sorted:
        if p in fluent:
            init_facts.append("(" + " ".join((p,) + args) + ")")
    reached: dict[str, int] = {}
    for f in init_facts:
        if f not in reached:
            reached[f] = len(reached)
    waiting: dict[str, list[int]] = {}
    count = []
    queue: list[int] = []
    for i, op in enumerate(raw_ops):
        c = 0
        for f in op[1]:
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
        for f in raw_ops[i][3]:
            if f not in reached:
                reached[f] = len(reached)
                for j in waiting.pop(f, ()):
                    count[j] -= 1
                    if count[j] == 0:
                        queue.append(j)

    facts = list(reached)
    index = reached
    operators: list[GroundOperator] = []
    get = index.__getitem__
    for i, (name, pre, neg, add, dele) in enumerate(raw_ops):
        if not reachable[i]:
            continue
        pre_s = frozenset(map(get, pre))
        neg_s = frozenset([index[f] for f in neg if f in index]) if neg else _EMPTY
        if neg_s and pre_s & neg_s:
            continue
        add_s = frozenset(map(get, add))
        if dele:
            del_s = frozenset([index[f] for f in dele if f in index])
            if del_s & add_s:
                del_s = del_s - add_s
        else:
            del_s = _EMPTY
        operators.append(_new_op(name, pre_s, neg_s, add_s, del_s))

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
    return GroundTask(
        facts=facts,
        init=init,
        goal_pos=frozenset(goal_pos),
        operators=operators,
        goal_neg=frozenset(goal_neg),
        name=problem.name,
    )

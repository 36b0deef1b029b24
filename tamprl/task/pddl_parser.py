"""A small, fast PDDL reader for the STRIPS fragment the task planner supports.

Why not the ``pddl`` PyPI package: it parses correctly (we use it as the reference in
tests and in the independent plan checker) but costs ~60 ms per domain and ~40 ms per
problem here, while the CLI budget for parse + ground + search is 20 ms. This reader is a
regex tokenizer plus a stack-based s-expression builder and takes well under a millisecond
on the benchmark files.

Supported: ``:strips``, ``:typing`` (type hierarchies, and ``(either t1 t2 ...)`` types of
parameters, predicate arguments, constants and objects), ``:negative-preconditions``,
``:equality`` (``(= ?a ?b)`` and ``(not (= ?a ?b))`` in preconditions), domain constants,
problem objects, positive and negative goal literals.
Anything else (conditional effects, quantifiers, disjunctions, numeric fluents, ...)
raises :class:`PDDLError` naming the file and, where known, the line.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

__all__ = [
    "Action",
    "Atom",
    "Domain",
    "PDDLError",
    "Problem",
    "TypeName",
    "parse_domain",
    "parse_domain_file",
    "parse_problem",
    "parse_problem_file",
    "type_members",
]

Atom = tuple[str, tuple[str, ...]]  # ("on", ("a", "b")); args are objects or ?variables
# A declared type ("block"), or the members of an (either t1 t2 ...) type: ("city", "airport").
# A parameter of an either type takes the objects of any member (and of its subtypes). An
# object or constant declared with one belongs to every member (PDDL 1.2 allows the
# syntax there; Fast Downward and the `pddl` package refuse it).
TypeName = str | tuple[str, ...]


def type_members(t: TypeName) -> tuple[str, ...]:
    """The declared types a type stands for: itself, or the members of an either type."""
    return t if isinstance(t, tuple) else (t,)

SUPPORTED_REQUIREMENTS = frozenset(
    {":strips", ":typing", ":negative-preconditions", ":equality"}
)


class PDDLError(Exception):
    """Malformed or unsupported PDDL. ``str(err)`` is one line: ``path: line N: message``."""

    def __init__(self, path: str, message: str, line: int | None = None):
        self.path = str(path)
        self.message = message
        self.line = line
        where = f"{self.path}: line {line}" if line is not None else self.path
        super().__init__(f"{where}: {message}")


@dataclass(frozen=True)
class Action:
    name: str
    parameters: tuple[tuple[str, TypeName], ...]  # (("?x", "block"), ...)
    pre_pos: tuple[Atom, ...]
    pre_neg: tuple[Atom, ...]
    pre_eq: tuple[tuple[str, str], ...]  # (= a b) terms
    pre_neq: tuple[tuple[str, str], ...]  # (not (= a b)) terms
    add: tuple[Atom, ...]
    delete: tuple[Atom, ...]


@dataclass
class Domain:
    name: str
    requirements: frozenset[str]
    types: dict[str, str | None]  # type -> parent (None for "object")
    constants: dict[str, TypeName]  # name -> type
    predicates: dict[str, tuple[TypeName, ...]]  # name -> parameter types
    actions: list[Action]
    path: str = "<domain>"

    def subtypes(self) -> dict[str, frozenset[str]]:
        """type -> the set of types that are it or below it in the hierarchy."""
        out: dict[str, set[str]] = {t: {t} for t in self.types}
        for t in self.types:
            p = self.types[t]
            seen = {t}
            while p is not None and p not in seen:
                out.setdefault(p, {p}).add(t)
                seen.add(p)
                p = self.types.get(p)
        return {t: frozenset(s) for t, s in out.items()}


@dataclass
class Problem:
    name: str
    domain_name: str
    objects: dict[str, TypeName]  # name -> type (problem objects only, not domain constants)
    init: frozenset[Atom]
    goal_pos: tuple[Atom, ...]
    goal_neg: tuple[Atom, ...]
    requirements: frozenset[str] = field(default_factory=frozenset)
    path: str = "<problem>"


# --------------------------------------------------------------------------- s-expressions

_TOKEN = re.compile(r";[^\n]*|[()]|[^\s()]+")


class _L(list):
    """A parenthesised list that remembers where it started (character offset)."""

    __slots__ = ("pos",)


class _Reader:
    def __init__(self, text: str, path: str):
        self.text = text
        self.path = str(path)

    def line(self, pos: int | None) -> int | None:
        return None if pos is None else self.text.count("\n", 0, pos) + 1

    def error(self, message: str, node=None, pos: int | None = None) -> PDDLError:
        if pos is None and isinstance(node, _L):
            pos = node.pos
        return PDDLError(self.path, message, self.line(pos))

    def sexpr(self) -> _L:
        stack: list[_L] = []
        top: _L | None = None
        for m in _TOKEN.finditer(self.text.lower()):
            tok = m.group()
            if tok == "(":
                node = _L()
                node.pos = m.start()
                if stack:
                    stack[-1].append(node)
                elif top is not None:
                    raise self.error("text after the closing parenthesis of define", pos=m.start())
                stack.append(node)
            elif tok == ")":
                if not stack:
                    raise self.error("unbalanced parentheses: unexpected ')'", pos=m.start())
                top = stack.pop()
            elif tok[0] == ";":
                continue
            elif not stack:
                raise self.error(f"unexpected token {tok!r} outside parentheses", pos=m.start())
            else:
                stack[-1].append(tok)
        if stack:
            raise self.error(
                f"unbalanced parentheses: {len(stack)} '(' never closed", pos=stack[-1].pos
            )
        if top is None:
            raise self.error("empty file: expected (define ...)")
        return top

    # ------------------------------------------------------------------ helpers

    def header(self, top: _L, kind: str) -> tuple[str, list]:
        if not top or top[0] != "define":
            raise self.error("expected (define ...)", top)
        if len(top) < 2 or not isinstance(top[1], _L) or len(top[1]) != 2 or top[1][0] != kind:
            raise self.error(f"expected ({kind} NAME) after define", top)
        name = top[1][1]
        if not isinstance(name, str):
            raise self.error(f"bad {kind} name", top[1])
        sections = []
        for sec in top[2:]:
            if not isinstance(sec, _L) or not sec or not isinstance(sec[0], str):
                raise self.error("expected a (:section ...)", sec if isinstance(sec, _L) else top)
            sections.append(sec)
        return name, sections

    def typed_list(self, items: list, node: _L, what: str) -> list[tuple[str, TypeName]]:
        """``a b - t c - (either u v) d`` -> [(a, t), (b, t), (c, (u, v)), (d, object)]."""
        out: list[tuple[str, TypeName]] = []
        pending: list[str] = []
        i = 0
        n = len(items)
        while i < n:
            tok = items[i]
            if not isinstance(tok, str):
                raise self.error(f"unexpected list in {what}", tok)
            if tok == "-":
                if i + 1 >= n:
                    raise self.error(f"'-' without a type name in {what}", node)
                if not pending:
                    raise self.error(f"'-' without names before it in {what}", node)
                typ = self.type_name(items[i + 1], node, what)
                out.extend((p, typ) for p in pending)
                pending = []
                i += 2
                continue
            pending.append(tok)
            i += 1
        out.extend((p, "object") for p in pending)
        return out

    def type_name(self, t, node: _L, what: str) -> TypeName:
        if isinstance(t, str):
            return t
        if not (t and t[0] == "either"):
            raise self.error(f"'-' without a type name in {what}", node)
        members = t[1:]
        if not members or not all(isinstance(m, str) for m in members):
            raise self.error(f"(either ...) takes one or more type names, in {what}", t)
        members = tuple(dict.fromkeys(members))  # duplicates dropped, order kept
        return members[0] if len(members) == 1 else members

    def requirements(self, sec: _L) -> frozenset[str]:
        reqs = []
        for r in sec[1:]:
            if not isinstance(r, str) or not r.startswith(":"):
                raise self.error("bad requirement", sec)
            if r not in SUPPORTED_REQUIREMENTS:
                raise self.error(
                    f"unsupported requirement {r} (supported: "
                    + ", ".join(sorted(SUPPORTED_REQUIREMENTS))
                    + ")",
                    sec,
                )
            reqs.append(r)
        return frozenset(reqs)


_UNSUPPORTED_FORMULAS = {
    "or": "disjunctive preconditions",
    "imply": "implications",
    "exists": "existential quantifiers",
    "forall": "universal quantifiers / forall",
    "when": "conditional effects",
    "increase": "numeric effects / action costs",
    "decrease": "numeric effects",
    "assign": "numeric effects",
    "scale-up": "numeric effects",
    "scale-down": "numeric effects",
    "<": "numeric comparisons",
    ">": "numeric comparisons",
    "<=": "numeric comparisons",
    ">=": "numeric comparisons",
}


class _DomainReader(_Reader):
    def parse(self) -> Domain:
        top = self.sexpr()
        name, sections = self.header(top, "domain")
        reqs: frozenset[str] = frozenset()
        types: dict[str, str | None] = {"object": None}
        constants: dict[str, str] = {}
        predicates: dict[str, tuple[str, ...]] = {}
        raw_actions: list[_L] = []
        for sec in sections:
            key = sec[0]
            if key == ":requirements":
                reqs = self.requirements(sec)
            elif key == ":types":
                for t, parent in self.typed_list(sec[1:], sec, ":types"):
                    if isinstance(parent, tuple):
                        raise self.error(f"type {t}: an (either ...) supertype is not supported", sec)
                    if t == "object":
                        continue
                    types[t] = parent
                    types.setdefault(parent, "object" if parent != "object" else None)
            elif key == ":constants":
                for c, t in self.typed_list(sec[1:], sec, ":constants"):
                    constants[c] = t
                    self._check_type(t, types, sec)
            elif key == ":predicates":
                for p in sec[1:]:
                    if not isinstance(p, _L) or not p or not isinstance(p[0], str):
                        raise self.error("bad predicate declaration", p if isinstance(p, _L) else sec)
                    params = self.typed_list(p[1:], p, f"predicate {p[0]}")
                    for v, t in params:
                        if not v.startswith("?"):
                            raise self.error(f"predicate {p[0]}: parameter {v!r} must start with '?'", p)
                        self._check_type(t, types, p)
                    predicates[p[0]] = tuple(t for _, t in params)
            elif key == ":action":
                raw_actions.append(sec)
            elif key in (":functions", ":derived", ":durative-action"):
                raise self.error(f"unsupported section {key}", sec)
            else:
                raise self.error(f"unknown domain section {key}", sec)
        self.types = types
        self.predicates = predicates
        self.constants = constants
        actions = [self.action(sec) for sec in raw_actions]
        names = [a.name for a in actions]
        if len(set(names)) != len(names):
            raise self.error("duplicate action name", top)
        return Domain(name, reqs, types, constants, predicates, actions, self.path)

    def _check_type(self, t: TypeName, types: dict, node) -> None:
        for m in type_members(t):
            if m not in types:
                raise self.error(f"undeclared type {m!r}", node)

    def action(self, sec: _L) -> Action:
        if len(sec) < 2 or not isinstance(sec[1], str):
            raise self.error("action without a name", sec)
        name = sec[1]
        fields: dict[str, object] = {}
        i = 2
        while i < len(sec):
            k = sec[i]
            if not isinstance(k, str) or not k.startswith(":") or i + 1 >= len(sec):
                raise self.error(f"action {name}: expected :parameters/:precondition/:effect", sec)
            fields[k] = sec[i + 1]
            i += 2
        for k in fields:
            if k not in (":parameters", ":precondition", ":effect"):
                raise self.error(f"action {name}: unknown field {k}", sec)
        pnode = fields.get(":parameters", _L())
        if not isinstance(pnode, _L):
            raise self.error(f"action {name}: :parameters must be a list", sec)
        params = self.typed_list(pnode, pnode if pnode else sec, f"action {name} parameters")
        scope: dict[str, str] = {}
        for v, t in params:
            if not v.startswith("?"):
                raise self.error(f"action {name}: parameter {v!r} must start with '?'", sec)
            if v in scope:
                raise self.error(f"action {name}: duplicate parameter {v}", sec)
            self._check_type(t, self.types, pnode if pnode else sec)
            scope[v] = t
        pos: list[Atom] = []
        neg: list[Atom] = []
        eq: list[tuple[str, str]] = []
        neq: list[tuple[str, str]] = []
        pre = fields.get(":precondition")
        if pre is not None:
            self.literals(pre, name, scope, pos, neg, eq, neq, effect=False, parent=sec)
        add: list[Atom] = []
        dele: list[Atom] = []
        eff = fields.get(":effect")
        if eff is not None:
            self.literals(eff, name, scope, add, dele, [], [], effect=True, parent=sec)
        return Action(name, tuple(params), tuple(pos), tuple(neg), tuple(eq), tuple(neq),
                      tuple(add), tuple(dele))

    def literals(self, node, aname, scope, pos, neg, eq, neq, effect, parent) -> None:
        where = f"action {aname} {'effect' if effect else 'precondition'}"
        if not isinstance(node, _L):
            raise self.error(f"{where}: expected a literal, got {node!r}", parent)
        if not node:
            return
        head = node[0]
        if head == "and":
            for sub in node[1:]:
                self.literals(sub, aname, scope, pos, neg, eq, neq, effect, node)
            return
        if head == "not":
            if len(node) != 2 or not isinstance(node[1], _L) or not node[1]:
                raise self.error(f"{where}: (not ...) takes one atom", node)
            inner = node[1]
            if inner[0] == "=":
                if effect:
                    raise self.error(f"{where}: equality in an effect", node)
                neq.append(self.eq_terms(inner, where, scope))
                return
            if inner[0] in _UNSUPPORTED_FORMULAS or inner[0] in ("and", "not"):
                raise self.error(f"{where}: negation of a compound formula is not supported", node)
            neg.append(self.atom(inner, where, scope))
            return
        if head == "=":
            if effect:
                raise self.error(f"{where}: equality in an effect", node)
            eq.append(self.eq_terms(node, where, scope))
            return
        if isinstance(head, str) and head in _UNSUPPORTED_FORMULAS:
            raise self.error(f"{where}: unsupported {_UNSUPPORTED_FORMULAS[head]} ({head})", node)
        pos.append(self.atom(node, where, scope))

    def term(self, t, where, scope, node) -> str:
        if not isinstance(t, str):
            raise self.error(f"{where}: nested term not allowed", node)
        if t.startswith("?"):
            if t not in scope:
                raise self.error(f"{where}: unknown variable {t}", node)
        elif t not in self.constants:
            raise self.error(f"{where}: unknown constant {t!r}", node)
        return t

    def eq_terms(self, node, where, scope) -> tuple[str, str]:
        if len(node) != 3:
            raise self.error(f"{where}: (= a b) takes two terms", node)
        return (self.term(node[1], where, scope, node), self.term(node[2], where, scope, node))

    def atom(self, node, where, scope) -> Atom:
        pred = node[0]
        if not isinstance(pred, str):
            raise self.error(f"{where}: bad atom", node)
        sig = self.predicates.get(pred)
        if sig is None:
            raise self.error(f"{where}: unknown predicate {pred!r}", node)
        args = tuple(self.term(t, where, scope, node) for t in node[1:])
        if len(args) != len(sig):
            raise self.error(
                f"{where}: predicate {pred} takes {len(sig)} argument(s), got {len(args)}", node
            )
        return (pred, args)


class _ProblemReader(_Reader):
    def __init__(self, text: str, path: str, domain: Domain | None):
        super().__init__(text, path)
        self.domain = domain

    def parse(self) -> Problem:
        top = self.sexpr()
        name, sections = self.header(top, "problem")
        dom = self.domain
        domain_name = None
        reqs: frozenset[str] = frozenset()
        objects: dict[str, str] = {}
        init_node = goal_node = None
        for sec in sections:
            key = sec[0]
            if key == ":domain":
                if len(sec) != 2 or not isinstance(sec[1], str):
                    raise self.error("expected (:domain NAME)", sec)
                domain_name = sec[1]
                if dom is not None and domain_name != dom.name:
                    raise self.error(
                        f"problem is for domain {domain_name!r} but the domain is {dom.name!r}", sec
                    )
            elif key == ":requirements":
                reqs = self.requirements(sec)
            elif key == ":objects":
                for o, t in self.typed_list(sec[1:], sec, ":objects"):
                    for m in type_members(t) if dom is not None else ():
                        if m not in dom.types:
                            raise self.error(f"object {o}: undeclared type {m!r}", sec)
                    objects[o] = t
            elif key == ":init":
                init_node = sec
            elif key == ":goal":
                goal_node = sec
            elif key == ":metric":
                raise self.error("unsupported section :metric", sec)
            else:
                raise self.error(f"unknown problem section {key}", sec)
        if domain_name is None:
            raise self.error("missing (:domain NAME)", top)
        if goal_node is None:
            raise self.error("missing (:goal ...)", top)
        known = dict(dom.constants) if dom is not None else {}
        known.update(objects)
        self.known = known
        init: set[Atom] = set()
        if init_node is not None:
            for a in init_node[1:]:
                if not isinstance(a, _L) or not a:
                    raise self.error(":init: expected ground atoms", init_node)
                if a[0] in ("not", "=", "at") and a[0] not in (dom.predicates if dom else ()):
                    if a[0] == "not":
                        raise self.error(":init: negative literals are not allowed (closed world)", a)
                    raise self.error(f":init: unsupported {a[0]!r} (numeric fluents / timed literals)", a)
                init.add(self.ground_atom(a, ":init"))
        if len(goal_node) != 2:
            raise self.error("(:goal ...) takes one formula", goal_node)
        gpos: list[Atom] = []
        gneg: list[Atom] = []
        self.goal(goal_node[1], gpos, gneg, goal_node)
        return Problem(name, domain_name, objects, frozenset(init), tuple(gpos), tuple(gneg),
                       reqs, self.path)

    def goal(self, node, pos, neg, parent) -> None:
        if not isinstance(node, _L):
            raise self.error(":goal: expected a literal", parent)
        if not node:
            return
        head = node[0]
        if head == "and":
            for sub in node[1:]:
                self.goal(sub, pos, neg, node)
        elif head == "not":
            if len(node) != 2 or not isinstance(node[1], _L) or not node[1]:
                raise self.error(":goal: (not ...) takes one atom", node)
            if node[1][0] in _UNSUPPORTED_FORMULAS or node[1][0] in ("and", "not", "="):
                raise self.error(":goal: negation of a compound formula / equality is not supported", node)
            neg.append(self.ground_atom(node[1], ":goal"))
        elif isinstance(head, str) and head in _UNSUPPORTED_FORMULAS:
            raise self.error(f":goal: unsupported {_UNSUPPORTED_FORMULAS[head]} ({head})", node)
        elif head == "=":
            raise self.error(":goal: equality goals are not supported", node)
        else:
            pos.append(self.ground_atom(node, ":goal"))

    def ground_atom(self, node: _L, where: str) -> Atom:
        pred = node[0]
        if not isinstance(pred, str):
            raise self.error(f"{where}: bad atom", node)
        args = node[1:]
        for t in args:
            if not isinstance(t, str):
                raise self.error(f"{where}: nested term in ({pred} ...)", node)
            if t.startswith("?"):
                raise self.error(f"{where}: variable {t} in a ground atom", node)
            if self.domain is not None and t not in self.known:
                raise self.error(f"{where}: undeclared object {t!r} in ({pred} ...)", node)
        if self.domain is not None:
            sig = self.domain.predicates.get(pred)
            if sig is None:
                raise self.error(f"{where}: unknown predicate {pred!r}", node)
            if len(sig) != len(args):
                raise self.error(
                    f"{where}: predicate {pred} takes {len(sig)} argument(s), got {len(args)}", node
                )
        return (pred, tuple(args))


# --------------------------------------------------------------------------- entry points


def parse_domain(text: str, path: str = "<domain>") -> Domain:
    return _DomainReader(text, path).parse()


def parse_problem(text: str, domain: Domain | None = None, path: str = "<problem>") -> Problem:
    """Parse a problem; with ``domain`` given, objects/predicates/arity are checked too."""
    return _ProblemReader(text, path, domain).parse()


def _read(path) -> str:
    try:
        return Path(path).read_text()
    except FileNotFoundError:
        raise PDDLError(str(path), "no such file") from None
    except IsADirectoryError:
        raise PDDLError(str(path), "is a directory, not a PDDL file") from None
    except UnicodeDecodeError:
        raise PDDLError(str(path), "not a text file") from None
    except OSError as e:
        raise PDDLError(str(path), e.strerror or str(e)) from None


def parse_domain_file(path) -> Domain:
    return parse_domain(_read(path), str(path))


def parse_problem_file(path, domain: Domain | None = None) -> Problem:
    return parse_problem(_read(path), domain, str(path))

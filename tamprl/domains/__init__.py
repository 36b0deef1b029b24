"""Domain registry: one folder per domain, looked up by name."""

from __future__ import annotations

KNOWN_DOMAINS = ("pickplace2d",)


class UnknownDomain(ValueError):
    pass


def get_domain(name: str, **options):
    """The TAMP domain object for ``name`` (imported lazily: domains pull in simulators);
    ``options`` go to its constructor (the recipe's ``planner`` section)."""
    if name == "pickplace2d":
        from tamprl.domains.pickplace2d.domain import PickPlace2DDomain

        return PickPlace2DDomain(**options)
    raise UnknownDomain(f"unknown domain {name!r}; known domains: {', '.join(KNOWN_DOMAINS)}")

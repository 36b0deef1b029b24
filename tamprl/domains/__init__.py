"""The domain registry: a domain is a folder under ``tamprl/domains/`` plus one
``register_domain`` line here. Entries are import paths, resolved on first use, so
importing tamprl loads no simulator and no generic module imports a domain folder."""

from __future__ import annotations

import importlib

from tamprl.domains.base import ActionVocabulary, Domain, DomainConfig, DomainConfigError, PolicyInputs

__all__ = ["DEFAULT_DOMAIN", "ActionVocabulary", "Domain", "DomainConfig", "DomainConfigError", "PolicyInputs", "UnknownDomain",
           "domain_class", "known_domains", "make_domain", "register_domain"]

_REGISTRY: dict[str, str] = {}


class UnknownDomain(ValueError):
    pass


def register_domain(name: str, target: str) -> None:
    """``target``: ``"package.module:ClassName"`` of a :class:`Domain` subclass."""
    _REGISTRY[name] = target


def known_domains() -> tuple[str, ...]:
    return tuple(sorted(_REGISTRY))


def domain_class(name: str) -> type[Domain]:
    if name not in _REGISTRY:
        raise UnknownDomain(f"unknown domain {name!r}; known domains: {', '.join(known_domains())}")
    module, _, cls = _REGISTRY[name].partition(":")
    return getattr(importlib.import_module(module), cls)


def make_domain(name: str, config: DomainConfig | dict | None = None) -> Domain:
    """The domain ``name`` with its recipe section (a config instance, a mapping of
    its keys, or None for the defaults)."""
    cls = domain_class(name)
    if isinstance(config, dict):
        config = cls.config_class(**config)
    if config is not None:
        config.validate()  # DomainConfigError naming the key
    return cls(config)


register_domain("pickplace2d", "tamprl.domains.pickplace2d.domain:PickPlace2DDomain")
register_domain("robosuite-pickplace", "tamprl.domains.robosuite_pickplace.domain:RoboSuitePickPlaceDomain")

DEFAULT_DOMAIN = "pickplace2d"  # a recipe without a domain section, and tamprl plan without --domain

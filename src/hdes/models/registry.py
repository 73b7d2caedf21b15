"""Model registry: `build(name, **options)` and `names()`."""

from __future__ import annotations

import inspect
from typing import Callable

from .base import DepthSegNet

_FACTORIES: dict[str, Callable[..., DepthSegNet]] = {}


def register(name: str) -> Callable[[Callable[..., DepthSegNet]], Callable[..., DepthSegNet]]:
    """Decorator registering a factory function (keyword-only options) under `name`."""

    def decorate(factory: Callable[..., DepthSegNet]) -> Callable[..., DepthSegNet]:
        if name in _FACTORIES:
            raise ValueError(f"model {name!r} is registered twice")
        _FACTORIES[name] = factory
        return factory

    return decorate


def names() -> list[str]:
    """Registered model names, in registration order."""
    return list(_FACTORIES)


def options(name: str) -> dict[str, object]:
    """The options `build(name, ...)` accepts, with their defaults."""
    signature = inspect.signature(_factory(name))
    return {p.name: p.default for p in signature.parameters.values()}


def build(name: str, **model_options: object) -> DepthSegNet:
    """Build a registered model; unknown names or options raise one clear error."""
    factory = _factory(name)
    accepted = options(name)
    unknown = sorted(set(model_options) - set(accepted))
    if unknown:
        raise TypeError(f"model {name!r} has no option {', '.join(unknown)}; it accepts: {', '.join(accepted)}")
    return factory(**model_options)


def _factory(name: str) -> Callable[..., DepthSegNet]:
    try:
        return _FACTORIES[name]
    except KeyError:
        raise ValueError(f"unknown model {name!r}; choose one of: {', '.join(_FACTORIES)}") from None

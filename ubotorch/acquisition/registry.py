"""A small registry of acquisition classes by name, for plug-ins and the BO loop.

>>> @register_acquisition("my-acq")
... class MyAcquisition(nn.Module): ...

``build_acquisition`` constructs any registered class (or a user's class or factory) from a
common context, passing each constructor only the arguments it declares, so EI
``(model, best_f, maximize)``, UCB ``(model, beta)`` and UEI ``(model, best_f, transform)`` all
build from the same call.
"""
from __future__ import annotations

import inspect
from typing import Any, Callable, Dict, List, Union

from torch import nn

__all__ = ["register_acquisition", "get_acquisition", "available_acquisitions", "build_acquisition"]

_REGISTRY: Dict[str, Callable[..., nn.Module]] = {}


def register_acquisition(name: str) -> Callable[[Callable[..., nn.Module]], Callable[..., nn.Module]]:
    """Decorator registering a class (or factory) under ``name``.

    Raises:
        ValueError: if ``name`` is empty or already registered to another object.
    """
    if not isinstance(name, str) or not name:
        raise ValueError(f"name must be a non-empty string, got {name!r}")
    key = name.lower()

    def decorator(factory: Callable[..., nn.Module]) -> Callable[..., nn.Module]:
        existing = _REGISTRY.get(key)
        if existing is not None and existing is not factory:
            raise ValueError(
                f"acquisition name {name!r} is already registered to {existing.__module__}.{existing.__qualname__}"
            )
        _REGISTRY[key] = factory
        return factory

    return decorator


def get_acquisition(name: str) -> Callable[..., nn.Module]:
    """The class (or factory) registered under ``name`` (case-insensitive).

    Raises:
        KeyError: naming the unknown name and listing the registered ones.
    """
    try:
        return _REGISTRY[str(name).lower()]
    except KeyError:
        raise KeyError(f"unknown acquisition {name!r}; registered: {', '.join(available_acquisitions())}") from None


def available_acquisitions() -> List[str]:
    """Sorted registered names."""
    return sorted(_REGISTRY)


def build_acquisition(acquisition: Union[str, Callable[..., nn.Module]], **context: Any) -> nn.Module:
    """Construct an acquisition from a name, class or factory and a context of keyword arguments.

    Only the context entries that the constructor declares are passed (all of them if it takes
    ``**kwargs``); e.g. context = {model, best_f, transform, maximize, beta}.
    """
    factory = get_acquisition(acquisition) if isinstance(acquisition, str) else acquisition
    if not callable(factory):
        raise TypeError(f"acquisition must be a registered name, a class or a factory, got {acquisition!r}")
    parameters = inspect.signature(factory).parameters
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in parameters.values()):
        return factory(**context)
    return factory(**{k: v for k, v in context.items() if k in parameters})

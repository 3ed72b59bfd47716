"""The method registry: every method's :class:`~stereonav.methods.spec.MethodSpec`, in registration order.

Everything that lists methods derives from here: ``--method`` choices, the training plan, the
agent factory, the benchmarks, the reproduction's runs and the report's labels and colours.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager

from stereonav.methods.spec import MethodSpec, ReportRow, RunSpec

_REGISTRY: dict[str, MethodSpec] = {}


def register(spec: MethodSpec) -> MethodSpec:
    """Add ``spec``; a name registered twice is an error (a second module claiming the same method)."""
    if spec.name in _REGISTRY:
        raise ValueError(f"method {spec.name!r} is already registered")
    if spec.learned and not spec.config:
        raise ValueError(f"method {spec.name!r} names a model but not its config class")
    if not spec.learned and spec.agent is None:
        raise ValueError(f"method {spec.name!r} has neither a model nor an agent factory")
    _REGISTRY[spec.name] = spec
    return spec


def unregister(name: str) -> None:
    _REGISTRY.pop(name, None)


@contextmanager
def registered(spec: MethodSpec) -> Iterator[MethodSpec]:
    """``spec`` registered for the duration of a ``with`` block (a toy method in a test)."""
    register(spec)
    try:
        yield spec
    finally:
        unregister(spec.name)


def get_method(name: str) -> MethodSpec:
    try:
        return _REGISTRY[name]
    except KeyError:
        raise ValueError(f"unknown method {name!r}; choose one of {', '.join(_REGISTRY)}") from None


def all_methods() -> tuple[MethodSpec, ...]:
    return tuple(_REGISTRY.values())


def method_names(where: Callable[[MethodSpec], bool] | None = None) -> tuple[str, ...]:
    """Registered names, in order; ``where`` keeps those it is true of (``lambda m: m.learned``)."""
    return tuple(m.name for m in _REGISTRY.values() if where is None or where(m))


def learned_methods() -> tuple[str, ...]:
    """Methods with a network (``stereonav train``)."""
    return method_names(lambda m: m.learned)


def report_rows() -> tuple[ReportRow, ...]:
    """Every name results are reported under: the main columns first, then the references."""
    rows = [r for m in _REGISTRY.values() for r in m.rows]
    return tuple([r for r in rows if not r.reference] + [r for r in rows if r.reference])


def reproduction_runs() -> tuple[RunSpec, ...]:
    """The reproduction's runs: main-table runs of the trained methods, their ablations, then the
    evaluated-only ones (the classical planner reads the ``snn`` run's model, so it comes last)."""
    runs = [r for m in _REGISTRY.values() for r in m.runs]
    return tuple([r for r in runs if r.trained and r.report_as] + [r for r in runs if r.trained and not r.report_as]
                 + [r for r in runs if not r.trained])

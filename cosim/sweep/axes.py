"""The axes of a sweep: the values one scenario field takes, and how axes combine.

An axis gives its values in one of three ways:

* ``values = [...]``: the list as written (any TOML values);
* ``range = {start, stop, num}``: ``num`` evenly spaced values from ``start`` to
  ``stop``, both included (``numpy.linspace``), or ``range = {start, stop, step}``:
  ``start, start + step, ...`` below ``stop`` (``stop`` excluded, as Python's
  ``range``; integers stay integers, e.g. seeds);
* ``random = {samples, seed, uniform = [low, high] | normal = [mean, std] |
  integers = [low, high]}``: ``samples`` draws of numpy's ``default_rng(seed)``
  (``integers``: ``low`` <= value < ``high``). The same seed gives the same values.

Axes are crossed (every combination); axes that name the same ``group`` are
zipped (their k-th values go together; they must have the same length), and
the groups are crossed in the order they first appear.
"""

from __future__ import annotations

import itertools
from typing import Any, Sequence

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class LinearRange(_Strict):
    """``num`` values from ``start`` to ``stop`` inclusive, or ``start`` by ``step`` below ``stop``."""
    start: float | int
    stop: float | int
    num: int | None = Field(None, ge=1)
    step: float | int | None = Field(None, gt=0)

    @model_validator(mode="after")
    def _num_or_step(self) -> "LinearRange":
        if (self.num is None) == (self.step is None):
            raise ValueError("give exactly one of num and step")
        if self.step is not None and not self.stop > self.start:
            raise ValueError(f"stop = {self.stop} must exceed start = {self.start}")
        return self

    def values(self) -> list[Any]:
        if self.num is not None:
            return [float(v) for v in np.linspace(self.start, self.stop, self.num)]
        if all(isinstance(v, int) for v in (self.start, self.stop, self.step)):
            return list(range(self.start, self.stop, self.step))
        count = int(np.ceil((self.stop - self.start) / self.step - 1e-12))
        return [float(self.start + k * self.step) for k in range(count)]


class RandomSamples(_Strict):
    """``samples`` seeded draws from one distribution."""
    samples: int = Field(ge=1)
    seed: int = Field(ge=0)
    uniform: tuple[float, float] | None = None
    normal: tuple[float, float] | None = None
    integers: tuple[int, int] | None = None

    @model_validator(mode="after")
    def _one_distribution(self) -> "RandomSamples":
        given = [d for d in ("uniform", "normal", "integers") if getattr(self, d) is not None]
        if len(given) != 1:
            raise ValueError("give exactly one distribution: uniform, normal or integers")
        low, high = getattr(self, given[0])
        if given[0] == "normal" and not high > 0:
            raise ValueError(f"normal standard deviation {high} must be positive")
        if given[0] != "normal" and not high > low:
            raise ValueError(f"{given[0]}: high = {high} must exceed low = {low}")
        return self

    def values(self) -> list[Any]:
        rng = np.random.default_rng(self.seed)
        if self.uniform is not None:
            return [float(v) for v in rng.uniform(*self.uniform, self.samples)]
        if self.normal is not None:
            return [float(v) for v in rng.normal(*self.normal, self.samples)]
        return [int(v) for v in rng.integers(*self.integers, self.samples)]


class Axis(_Strict):
    """One scenario field (a dotted path, as ``--set``) and the values it takes."""
    field: str = Field(min_length=1, description="dotted path of a scenario field, e.g. seed or "
                       "plant.parameters.uneven_scale")
    values: list[Any] | None = Field(None, min_length=1)
    range: LinearRange | None = None
    random: RandomSamples | None = None
    group: str | None = Field(None, description="axes of one group are zipped, groups crossed")

    @model_validator(mode="after")
    def _one_source(self) -> "Axis":
        given = [s for s in ("values", "range", "random") if getattr(self, s) is not None]
        if len(given) != 1:
            raise ValueError("give exactly one of values, range and random")
        return self

    @property
    def keys(self) -> tuple[str, ...]:
        return tuple(self.field.split("."))

    def points(self) -> list[Any]:
        """The axis's values, in order."""
        if self.values is not None:
            return list(self.values)
        return (self.range or self.random).values()


class AxisLengthError(ValueError):
    """Zipped axes of different lengths."""


def combinations(axes: Sequence[Axis]) -> list[dict[str, Any]]:
    """Every point of the sweep's space: one ``{field: value}`` per run, in file order
    (the first group varies slowest)."""
    groups: dict[str, list[Axis]] = {}
    for index, axis in enumerate(axes):
        groups.setdefault(axis.group if axis.group is not None else f"#{index}", []).append(axis)
    blocks = [_zipped(name, members) for name, members in groups.items()]
    return [dict(itertools.chain.from_iterable(p.items() for p in point))
            for point in itertools.product(*blocks)]


def _zipped(group: str, axes: list[Axis]) -> list[dict[str, Any]]:
    columns = [axis.points() for axis in axes]
    lengths = {len(c) for c in columns}
    if len(lengths) > 1:
        sizes = ", ".join(f"{a.field} {len(c)}" for a, c in zip(axes, columns))
        raise AxisLengthError(f"axes of group {group!r} must have the same number of values "
                              f"(have {sizes})")
    return [{a.field: c[k] for a, c in zip(axes, columns)} for k in range(lengths.pop())]

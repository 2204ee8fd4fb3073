"""The parts the hand-placed suites (:mod:`~optimizers.benchmark.suite_v2`,
:mod:`~optimizers.benchmark.suite_v3`) build their scenarios and tables from: a built-in arm
with other passive joints, a square obstacle, a named variant of a scenario with its own
obstacles, and numbers written as the docs write them.
"""

from __future__ import annotations

import dataclasses

from ua_env.scenarios.scenario import Polygon, Scenario, load_scenario

__all__ = ["arm_variant", "square", "thousands", "variant", "with_physical_twins"]


def arm_variant(base: str, *, passive: tuple[int, ...] | None = None) -> Scenario:
    """The built-in scenario ``base``, its arm's passive joints replaced if given."""
    scenario = load_scenario(base)
    if passive is not None:
        scenario = dataclasses.replace(
            scenario, arm=dataclasses.replace(scenario.arm, passive=passive)
        )
    return scenario


def square(center: tuple[float, float], half: float) -> Polygon:
    """An axis-aligned square obstacle of half-width ``half`` [m] around ``center``."""
    (x, y), h = center, half
    return Polygon(((x - h, y - h), (x + h, y - h), (x + h, y + h), (x - h, y + h)))


def variant(name: str, base: Scenario, description: str, obstacles) -> Scenario:
    """``base`` named ``name``, described, with ``obstacles`` instead of its own."""
    return dataclasses.replace(base, name=name, description=description, obstacles=tuple(obstacles))


def thousands(value: float) -> str:
    """A whole number with its thousands set apart by spaces, as the docs write them."""
    return f"{value:,.0f}".replace(",", " ")


def with_physical_twins(table: list[tuple], ids) -> list[tuple]:
    """``table``'s rows ``(id, purpose, base, obstacles)`` and, after them, for each id of
    ``ids``, its twin on the physical plant (``<id>-physical``)."""
    return table + [
        (f"{sid}-physical", f"{purpose}; on the physical plant", base.with_plant("physical"),
         obstacles)
        for sid, purpose, base, obstacles in table
        if sid in ids
    ]  # fmt: skip

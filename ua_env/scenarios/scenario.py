"""Scenarios: the complete, immutable description of one planning problem.

A :class:`Scenario` says everything a rollout needs and nothing else: the arm and which of
its joints are passive, the obstacles and how they move, the virtual spring-damper
constants, the controller gains, the start and goal states, the time grid and the cost
weights. Scenarios are plain data: frozen dataclasses that round-trip through TOML files
(:func:`load_scenario`, :func:`save_scenario`). Variants are made with
:func:`dataclasses.replace`, never by mutation.

Conventions (used everywhere in ua-env):

* Lengths in metres, masses in kilograms, angles in radians, times in seconds.
* Joint indices are 0-based: joint 0 is at the base, link ``i`` runs from joint ``i`` to
  joint ``i + 1``. The paper's "joint 3 is passive" is ``passive = [2]`` here.
* A state is ``x = (q_0 .. q_{n-1}, qdot_0 .. qdot_{n-1})`` with *relative* joint angles.

The built-in scenarios live as TOML files in ``ua_env/scenarios/``; ``load_scenario("paper")``
reads ``paper.toml``. See ``docs/scenario_format.md`` for the file format.

This module is the documented import path of every scenario name; the code lives in
:mod:`~ua_env.scenarios.parts` (the arm, obstacles, gains and limits),
:mod:`~ua_env.scenarios.definition` (:class:`Scenario` and its table layout) and
:mod:`~ua_env.scenarios.toml_io` (the files).
"""

from __future__ import annotations

from ua_env.scenarios.definition import Scenario
from ua_env.scenarios.parts import (
    Arm,
    Circle,
    Controller,
    Limits,
    Motion,
    Obstacle,
    Polygon,
    ScenarioError,
    Segment,
    VirtualSpringDamper,
)
from ua_env.scenarios.toml_io import builtin_scenarios, load_scenario, save_scenario, tomllib
from ua_env.scenarios.uncertainty import Uncertainty

__all__ = [
    "Arm",
    "Circle",
    "Controller",
    "Limits",
    "Motion",
    "Obstacle",
    "Polygon",
    "Scenario",
    "ScenarioError",
    "Segment",
    "Uncertainty",
    "VirtualSpringDamper",
    "builtin_scenarios",
    "load_scenario",
    "save_scenario",
    "tomllib",
]

"""What a training command leaves in its output folder, written the same way by every one.

* ``result.json``: the best sequence and its rollout summary, the solver settings, the
  evaluations and wall time, the package versions, the command line and the scenario itself
  (so that ``ua-replay`` and anyone else can rebuild the exact problem from the file alone);
* ``trajectory.csv``: the best rollout step by step;
* ``<name>.csv``: any table of rows (e.g. the GA's logbook);
* PNG figures: joint angles against time, the motion diagram, the convergence curve.

JSON has no infinity: a missing clearance (no obstacles) is written as ``null``.

This module owns the ``result.json`` format both ways: the trainers write it through
:class:`RunOutput`, and :func:`load_result` reads it back (for ``ua-replay``,
:mod:`optimizers.cli.replay`).
"""

from __future__ import annotations

import csv
import dataclasses
import io
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from optimizers.common.run_files import command_line, package_versions, write_csv, write_json
from ua_env.io.atomic import atomic_write_text
from ua_env.io.checks import is_int
from ua_env.io.text_input import parse_json, read_text_file
from ua_env.rollouts.simulate import SimulationResult
from ua_env.scenarios.scenario import Scenario, ScenarioError

__all__ = [
    "PAPER_FINAL_ANGLES",
    "ResultFileError",
    "load_result",
    "RunOutput",
    "command_line",
    "package_versions",
    "write_csv",
    "write_figures",
    "write_json",
    "write_trajectory_csv",
]

#: Final joint angles the paper reports on its scenario [rad] (section 5.2).
PAPER_FINAL_ANGLES = {
    "paper, VSDM": (1.042, 1.022, 1.025),
    "paper, CTM": (1.191, 1.123, 1.052),
}

def write_trajectory_csv(result: SimulationResult, path: str | Path) -> Path:
    """The rollout step by step: t, q_i, qdot_i, clearance, active PSC, torques."""
    n = result.scenario.n_joints
    m = result.torques.shape[1]
    header = (
        ["t"]
        + [f"q{i}" for i in range(n)]
        + [f"qdot{i}" for i in range(n)]
        + ["clearance", "psc"]
        + [f"torque{a}" for a in result.scenario.arm.active]
    )
    handle = io.StringIO(newline="")
    writer = csv.writer(handle)
    writer.writerow(header)
    for k in range(result.states.shape[0]):
        # Torques and the PSC belong to the step that starts at row k; the last row has none.
        step = k < result.steps
        writer.writerow(
            [f"{result.times[k]:.4f}"]
            + [repr(float(v)) for v in result.states[k]]
            + [repr(float(result.clearances[k]))]
            + [int(result.controllers[k]) if step else ""]
            + ([repr(float(v)) for v in result.torques[k]] if step else [""] * m)
        )
    return atomic_write_text(path, handle.getvalue())


def write_figures(
    result: SimulationResult,
    out: str | Path,
    *,
    history: Iterable | None = None,
    label: str = "",
    reference: Mapping[str, tuple[float, ...]] | None = None,
) -> list[Path]:
    """Joint angles, motion diagram and (with ``history``) convergence PNGs in ``out``."""
    from ua_env.viz import plotting
    from ua_env.viz.run_figures import plot_convergence

    out = Path(out)
    title = f"{result.scenario.name}{': ' + label if label else ''}"
    paths = [
        plotting.plot_joint_angles(result, out / "joint_angles.png", title=title,
                                   reference=reference),
        plotting.plot_motion_diagram(result, out / "motion.png", title=title),
    ]  # fmt: skip
    if history is not None:
        paths.append(plot_convergence(history, out / "convergence.png", title=title))
    return paths


class ResultFileError(ValueError):
    """A ``result.json`` cannot be read back; the message names the file and the problem.
    (``optimizers.cli.replay.ResultFileError`` is this class.)"""


def load_result(result_path: str | Path) -> tuple[Scenario, np.ndarray, bool, dict[str, Any]]:
    """Read and check a trainer's ``result.json``.

    Returns:
        ``(scenario, sequence, virtual_force, best)``: the rebuilt
        :class:`~ua_env.scenarios.scenario.Scenario`, the checked PSC sequence (int64, one index per
        switching interval), the VSDM switch and the raw ``"best"`` object.

    Raises:
        ResultFileError: the file is missing or unreadable, is not JSON, lacks a key, or holds
            an invalid scenario or sequence. The message says which.
    """
    from ua_env.rollouts.simulate import validate_sequence

    path = Path(result_path)
    try:
        text = read_text_file(path, what="result file", error=ResultFileError)
    except FileNotFoundError as exc:
        raise ResultFileError(str(exc)) from None
    data = parse_json(text, f"'{path}'", error=ResultFileError)
    if not isinstance(data, dict):
        raise ResultFileError(f"'{path}' must hold a JSON object, got a {type(data).__name__}")
    missing = [key for key in ("scenario", "virtual_force", "best") if key not in data]
    if missing:
        raise ResultFileError(f"'{path}' lacks the key(s) {', '.join(repr(k) for k in missing)}")
    if not isinstance(data["scenario"], dict):
        raise ResultFileError(f"'{path}': 'scenario' must be an object (the scenario's tables)")
    try:
        scenario = Scenario.from_dict(data["scenario"], source=f"'{path}' scenario")
    except ScenarioError as exc:
        raise ResultFileError(f"'{path}': invalid scenario: {exc}") from None
    virtual_force = data["virtual_force"]
    if not isinstance(virtual_force, bool):
        raise ResultFileError(
            f"'{path}': 'virtual_force' must be true or false, got {virtual_force!r}"
        )
    best = data["best"]
    if not isinstance(best, dict):
        raise ResultFileError(f"'{path}': 'best' must be an object with a 'sequence'")
    if "sequence" not in best:
        raise ResultFileError(f"'{path}' lacks the key 'best.sequence'")
    raw = best["sequence"]
    if not isinstance(raw, list) or not all(is_int(c) for c in raw):
        raise ResultFileError(
            f"'{path}': 'best.sequence' must be a list of integer PSC indices, got {raw!r}"
        )
    try:
        sequence = validate_sequence(
            raw, scenario.n_intervals, scenario.n_pscs
        )
    except (TypeError, ValueError) as exc:
        raise ResultFileError(
            f"'{path}': invalid 'best.sequence' for {scenario.name!r}: {exc}"
        ) from None
    return scenario, sequence, virtual_force, best


@dataclasses.dataclass
class RunOutput:
    """The closing of a training command (``ua-train-ga``, ``ua-train-ppo``), written once:
    the best rollout's ``trajectory.csv`` and figures, ``result.json`` with the record of
    where it came from, and the summary printed unless ``quiet``.

    Attributes:
        out: the output folder.
        rollout: the best sequence's rollout.
        solver_label: how the figures name the solver (``"GA"``, ``"MaskablePPO"``).
        virtual_force: whether the rollout ran the VSDM (the figures say VSDM or CTM).
        figures: draw the figures (``--no-figures`` turns them off).
        quiet: print nothing.
    """

    out: Path
    rollout: SimulationResult
    solver_label: str
    virtual_force: bool
    figures: bool = True
    quiet: bool = False

    @property
    def label(self) -> str:
        """``"<solver>, VSDM"`` or ``"<solver>, CTM (no virtual force)"``."""
        method = "VSDM" if self.virtual_force else "CTM (no virtual force)"
        return f"{self.solver_label}, {method}"

    def write_rollout(self, history: Iterable | None = None) -> list[Path]:
        """``trajectory.csv``, and unless figures are off the joint angles, the motion diagram
        and (with ``history``) the convergence curve; the figures' paths."""
        write_trajectory_csv(self.rollout, self.out / "trajectory.csv")
        if not self.figures:
            return []
        scenario = self.rollout.scenario
        reference = PAPER_FINAL_ANGLES if scenario.name == "paper" else None
        return write_figures(
            self.rollout, self.out, history=history, label=self.label, reference=reference
        )

    def write_result(self, record: Mapping[str, Any], after: Mapping[str, Any] = ()) -> Path:
        """``result.json``: ``record``, then the command, the package versions and the
        scenario (so that the file alone rebuilds the problem), then ``after``."""
        return write_json(
            self.out / "result.json",
            {
                **record,
                "command": command_line(),
                "versions": package_versions(),
                "scenario": self.rollout.scenario.to_dict(),
                **dict(after),
            },
        )

    def report(self, lines: Sequence[str], figures: Sequence[Path]) -> None:
        """Print the rollout's summary, ``lines``, and the figures written (unless quiet)."""
        if self.quiet:
            return
        print(self.rollout.summary())
        for line in lines:
            print(line)
        if figures:
            print(f"figures         {', '.join(str(p) for p in figures)}")

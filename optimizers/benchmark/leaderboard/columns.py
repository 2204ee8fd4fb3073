"""The columns of the leaderboard's tables, written once: ``leaderboard.md``
(:mod:`~optimizers.benchmark.leaderboard.report`) and ``leaderboard.html``
(:mod:`~optimizers.benchmark.leaderboard.web_report`) render the same :class:`Column` lists,
so a column added here appears in both, with the same title and text.

A column gives a cell's text for a row (an aggregate of :func:`~optimizers.benchmark.
leaderboard.stats.aggregate` or a ranking row of :func:`~optimizers.benchmark.leaderboard.
stats.rank`) and, for the page's sortable tables, the number it sorts by (None: a dash,
sorted last). Wall-time columns come last: they are the only cells that differ between two
runs of the same jobs.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from ua_env.rollouts.robustness_sweep import CRITERIA

__all__ = [
    "CSV_NUMBERS",
    "RANKING",
    "RANKING_ROBUST",
    "RANKING_NOTE",
    "SCENARIO_NOTE",
    "ROBUST",
    "SWEEP_NOTE",
    "SWEEP_SCORE",
    "SWEEP_TABLE",
    "Column",
    "number_text",
    "ranking_columns",
    "scenario_columns",
    "seed_text",
]

Row = Mapping[str, Any]


def number_text(value: Any, spec: str = ".6g") -> str:
    """``value`` formatted with ``spec``; a dash for None, a string as it is."""
    if value is None:
        return "—"
    if isinstance(value, str):
        return value
    return format(value, spec)


def seed_text(seeds: Iterable[int]) -> str:
    """``0-4`` for a run of consecutive seeds, else a comma list."""
    seeds = sorted(set(seeds))
    if not seeds:
        return "-"
    if len(seeds) > 2 and seeds == list(range(seeds[0], seeds[-1] + 1)):
        return f"{seeds[0]}-{seeds[-1]}"
    return ",".join(str(s) for s in seeds)


@dataclass(frozen=True)
class Column:
    """One column: its title, the cell's text for a row, and the number a sortable table
    sorts it by (``numeric=False``: the text, e.g. a solver's name)."""

    title: str
    text: Callable[[Row], str]
    value: Callable[[Row], float | None] | None = None

    @property
    def numeric(self) -> bool:
        return self.value is not None


def _field(key: str, spec: str = ".6g", scale: float = 1.0) -> Column:
    """A column showing the number ``row[key]`` (times ``scale``)."""

    def value(row: Row) -> float | None:
        v = row.get(key)
        return None if v is None or isinstance(v, str) else float(v) * scale

    def text(row: Row) -> str:
        v = value(row)
        if v is not None and spec.endswith("d"):  # an integer's format takes no float
            v = round(v)
        return number_text(row.get(key) if v is None else v, spec)

    return Column(key, text, value)


def _titled(title: str, column: Column) -> Column:
    return Column(title, column.text, column.value)


#: Below this many seeds an interval is printed as undefined (as stats.MIN_SEEDS_FOR_INTERVAL).
MIN_SEEDS = 3
UNDEFINED = "CI undefined"


def _score_text(row: Row) -> str:
    text = number_text(row["score_mean"])
    if row.get("kind") == "submission":
        return text
    if row["runs"] < MIN_SEEDS:
        return f"{text} ({UNDEFINED})"
    if row["score_ci95"] is not None:
        text += f" ± {number_text(row['score_ci95'], '.3g')}"
    return text


def _iqm_text(row: Row) -> str:
    if row.get("score_iqm") is None:
        return "—"
    if row.get("score_low") is None:
        return f"{row['score_iqm']:.3f} ({UNDEFINED})"
    return f"{row['score_iqm']:.3f} [{row['score_low']:.3f}, {row['score_high']:.3f}]"


def _percent(key: str, spec: str = ".1f") -> Column:
    """A column showing the share ``row[key]`` in per cent (``spec``: its format, e.g.
    ``"+.2f"`` for a signed gap)."""

    def value(row: Row) -> float | None:
        v = row.get(key)
        return None if v is None else 100.0 * float(v)

    def text(row: Row) -> str:
        v = value(row)
        return "—" if v is None else f"{format(v, spec)} %"

    return Column(key, text, value)


def _evaluations_text(row: Row) -> str:
    used, budget = row.get("evaluations_mean"), row.get("budget")
    if used is None:
        return "—"
    if not budget:
        return f"{used:.0f} / several"
    return f"{used:.0f} / {budget} ({used / budget:.0%})"


def _seeds(row: Row) -> str:
    return row["seeds"] if isinstance(row["seeds"], str) else seed_text(row["seeds"])


def _robust_success_text(row: Row) -> str:
    if "robust_trials" not in row:
        return "—"
    return (f"{row['robust_successes']}/{row['robust_trials']} "
            f"({row['robust_success_low']:.0%} .. {row['robust_success_high']:.0%})")  # fmt: skip


def _robust_success_value(row: Row) -> float | None:
    return row.get("robust_success_rate") if "robust_trials" in row else None


#: The overall ranking (:func:`~optimizers.benchmark.leaderboard.stats.rank` with
#: :func:`~optimizers.benchmark.leaderboard.stats.ranking_details`): who wins by how much.
RANKING: tuple[Column, ...] = (
    _titled("#", _field("place", "d")),
    Column("solver", lambda row: row["solver"]),
    Column("normalised score (IQM, 95% CI)", _iqm_text, lambda row: row.get("score_iqm")),
    _titled("success", _percent("success_rate", ".0f")),
    _titled("gap to best known E", _percent("gap_best", "+.2f")),
    _titled("gap to lower bound", _percent("gap_bound", "+.2f")),
    Column("evaluations / budget", _evaluations_text,
           lambda row: row.get("evaluations_share")),
    _titled("mean rank", _field("mean_rank", ".2f")),
    _titled("solved", _field("solved", "d")),
    _titled("scenarios", _field("scenarios", "d")),
    _titled("total wall time [s]", _field("wall_time_total", ".1f")),
)


def _ranking_robust_text(row: Row) -> str:
    if "robust_trials" not in row:
        return "—"
    return (f"{row['robust_successes']}/{row['robust_trials']} = {row['robust_success_rate']:.0%} "
            f"({row['robust_success_low']:.0%} .. {row['robust_success_high']:.0%})")  # fmt: skip


#: The ranking's columns on a robustness board: the track's metrics after the success.
RANKING_ROBUST: tuple[Column, ...] = (
    *RANKING[:4],
    Column("robust success (95% CI)", _ranking_robust_text,
           lambda row: row.get("robust_success_rate")),
    _titled("robust CVaR-90", _field("robust_cvar", ".4g")),
    *RANKING[4:],
)


def _sweep_text(row: Row) -> str:
    """The sweep score over the seeds: mean [95 % t interval], undefined below 3 seeds."""
    if row.get("sweep_score_mean") is None:
        return "—"
    text = f"{row['sweep_score_mean']:.3f}"
    if row.get("sweep_score_low") is None:
        return f"{text} ({UNDEFINED})"
    return f"{text} [{row['sweep_score_low']:.3f}, {row['sweep_score_high']:.3f}]"


#: The sweep track's score column (ranking, scenario and sweep tables alike).
SWEEP_SCORE = Column("sweep score (95% CI)", _sweep_text, lambda row: row.get("sweep_score_mean"))
#: The sweep track's table: the score per criterion (the mean over the seeds' plans), then
#: the overall score (:mod:`~optimizers.benchmark.leaderboard.sweep_report`).
SWEEP_TABLE: tuple[Column, ...] = (
    Column("solver", lambda row: row["solver"]),
    Column("seeds", lambda row: str(row.get("sweep_runs", "—"))),
    Column("mode", lambda row: row.get("sweep_mode", "—")),
    *(_titled(name.replace("_", " "), _field(f"sweep_{name}", ".2f")) for name in CRITERIA),
    SWEEP_SCORE,
)


def ranking_columns(robust: bool, sweep: bool = False) -> tuple[Column, ...]:
    """The ranking's columns, with the robustness track's if ``robust`` and the sweep
    track's score (what a sweep board ranks by) after the solver if ``sweep``."""
    if sweep:
        return (*RANKING[:2], SWEEP_SCORE, *RANKING[2:])
    return RANKING_ROBUST if robust else RANKING

#: The robustness track's columns of a scenario table (a dash where a row has none).
ROBUST: tuple[Column, ...] = (
    Column("robust success (95% CI)", _robust_success_text, _robust_success_value),
    _titled("robust E", _field("robust_energy_mean")),
    _titled("CVaR-90", _field("robust_cvar", ".4g")),
)

_SCENARIO_HEAD: tuple[Column, ...] = (
    _titled("#", _field("rank", "g")),
    Column("solver", lambda row: row["solver"]),
    Column("seeds", _seeds),
    Column("score (mean ± 95% CI)", _score_text, lambda row: row["score_mean"]),
    _titled("E", _field("energy_mean")),
    Column(
        "success",
        lambda row: f"{row['success_rate']:.0%}",
        lambda row: row["success_rate"],
    ),
    Column(  # completed without reaching the goal counts here, not as a success
        "completed",
        lambda row: "—" if row.get("completion_rate") is None else f"{row['completion_rate']:.0%}",
        lambda row: row.get("completion_rate"),
    ),
    _titled("final error [rad]", _field("final_error_mean", ".4f")),
    _titled("min clearance [m]", _field("min_clearance", ".4f")),
    _titled("cost", _field("cost_mean", ".3g")),
)
_SCENARIO_TAIL: tuple[Column, ...] = (
    _titled("evaluations", _field("evaluations_mean", ".0f")),
    _titled("wall time [s]", _field("wall_time_mean", ".2f")),
)


#: The numbers of an aggregate that ``leaderboard.csv`` holds raw (beside its keys and the
#: robustness track's fields), in the order of the scenario tables.
CSV_NUMBERS = ("score_mean", "score_ci95", "energy_mean", "success_rate", "completion_rate",
               "final_error_mean", "min_clearance", "cost_mean", "evaluations_mean",
               "wall_time_mean")  # fmt: skip


def scenario_columns(robust: bool, sweep: bool = False) -> tuple[Column, ...]:
    """The columns of one scenario's table, with the robustness track's if ``robust`` and
    the sweep score if ``sweep``."""
    return (_SCENARIO_HEAD[:3] + ((SWEEP_SCORE,) if sweep else ()) + _SCENARIO_HEAD[3:]
            + (ROBUST if robust else ()) + _SCENARIO_TAIL)  # fmt: skip


#: What the scenario tables' columns mean (both renderings).
SCENARIO_NOTE = (
    "Score: mean ± half-width of the 95 % t interval over the seeds. E, final error "
    "(max_i abs(q_i − q_d,i) at the end) and min clearance (smallest link–obstacle "
    "distance) count completed runs only (— if none completed). Success: runs that "
    "reached the goal (completed within the scenario's goal tolerance) / runs; "
    "completed: runs without a failure, goal reached or not, / runs. Cost: the mean "
    "episode safety cost over the runs, in Safety-Gymnasium's convention: the switching "
    "intervals in which the arm came closer to an obstacle than the dangerous zone's "
    "width d_r (the PSC env's info['cost'] summed; — for rows written before the field)."
)

#: What the ranking's columns mean (both renderings).
RANKING_NOTE = (
    "Normalised score: the IQM of best known E / E per run (0 for a failure or a miss of the "
    "goal) with its 95 % stratified bootstrap interval ('CI undefined' below 3 seeds). "
    "Success: runs that reached the goal / runs. Gap to best known E (to the suite's proven "
    "lower bound): the mean over the scenarios it solved of the mean E of its "
    "goal-reaching runs there / that reference − 1. Evaluations / budget: the mean "
    "rollouts a job used of its budget (less: a wall-time limit stopped it, or the solver "
    "had no new sequence to try)."
)

#: What the sweep track's tables mean (both renderings).
SWEEP_NOTE = (
    "Each row's plan (or closed-loop policy) swept on the entry's grid "
    "(ua_env.robustness_sweep, RealAIGym's six criteria, on held-out noise streams): a level "
    "passes when more than half its repeats reach the goal with no failure; a criterion's "
    "score is the share of its levels passed, the sweep score their mean. Per criterion: the "
    "mean over the seeds; the sweep score: the mean with its 95 % t interval over the seeds "
    "('CI undefined' below 3 seeds). The overall ranking ranks by it: on each entry by the "
    "sweep score, then the mean rank over the entries."
)

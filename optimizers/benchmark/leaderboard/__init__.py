"""``ua-leaderboard`` / ``leaderboard.py``: every solver on every scenario of the benchmark suite.

Run mode: each *job* is one solver on one scenario of the suite with one seed, and every job
gets the same budget of evaluations (distinct rollouts, :mod:`optimizers.solvers.base`), so the
solvers are compared at equal cost::

    ua-leaderboard                     # all but ppo, mpc, optuna-tpe; ua-bench-v3, seeds 0..4
    ua-leaderboard --solvers ga,random --seeds 10 --budget 20000 --out runs/lb
    ua-leaderboard --suite ua-bench-v1 --scenarios paper,random-00 --seeds 0,1 --budget 300 \\
        --solver-settings '{"ga": {"population": 20, "generations": 5}}'
    ua-leaderboard --backend ray                     # a local Ray cluster of --workers CPUs
    ua-leaderboard --backend ray --address auto      # an existing cluster (``ray start``)

Submission mode scores the sequences of a planner that ran elsewhere, without any search::

    ua-leaderboard --submission my-planner.json [--suite ...] [--out DIR]

where the file is ``{"name": "my-planner", "sequences": {"paper": [2, 2, ...], ...}}``: one
PSC sequence per scenario id of the suite (any subset of the suite). Each sequence is
played with :func:`ua_env.simulate`; its row shows seed and evaluations as ``-``. A bad
file (not JSON, an unknown scenario id, a sequence of the wrong length, a gene that is not
an integer PSC index) is refused with a one-line message naming the problem, exit code 2.

Options (run mode):

===================== ===========================================================
``--suite``           packaged suite name or suite TOML path (``ua-bench-v3``)
``--scenarios``       comma-separated scenario ids of the suite (default: all)
``--solvers``         comma-separated solver names (default: every registered
                      solver but ``ppo`` and ``mpc``, including third-party ones registered
                      through the ``ua_env.solvers`` entry-point group)
``--seeds``           ``0,1,2`` (a list; ``5,`` for the single seed 5) or ``N``
                      meaning 0 .. N-1 (default 5)
``--budget``          evaluations per job (default 5000)
``--time-limit``      wall-time limit of every job in seconds, the same for every
                      solver (default ``DEFAULT_TIME_LIMIT``, 300 s: the full default
                      budget fits for every solver on a loaded 2-core machine;
                      ``none``: no limit); rows record it and ``stopped_by``
``--solver-settings`` JSON object of constructor arguments per solver, e.g.
                      ``'{"ga": {"population": 50}}'`` (an OMPL planner's own
                      ``time_limit`` is the same deadline; the smaller wins)
``--trust-pickle``    let the ``ppo`` solver's ``model_path`` be a Stable-Baselines3
                      ``.zip`` (it loads through pickle and can run code)
``--backend``         ``local`` (a process pool) or ``ray``
``--address``         Ray cluster address (``auto``: ``RAY_ADDRESS`` or the cluster
                      of ``ray start``); without it a local cluster is started
``--workers``         parallel jobs (default: the CPU count); with ``--address``
                      the cluster's own CPUs decide
``--out``             output folder (default ``leaderboard/``)
``--export-ompl-db``  also write the suite's runs to this SQLite file in the schema of
                      OMPL's benchmark database (:mod:`optimizers.benchmark.leaderboard.ompl_db`)
``--heldout-models``  held-out true plants each plan is judged on, on a robustness
                      suite such as ``ua-robust-v1`` (default 100, at most 1000)
``--stats-reps``      bootstrap replications of the suite statistics (default 2000)
``--quiet``           no progress lines on stderr
``--progress``        how the jobs' and the report's progress shows on stderr: ``auto``
                      (a bar on a terminal, else a line every 10 s), ``bar``,
                      ``lines[:SECONDS]``, ``none`` (:mod:`optimizers.common.progress`);
                      the line per finished job is printed in every mode but ``--quiet``
===================== ===========================================================

Parallelism: jobs run in separate worker processes (``spawn`` processes for the local
backend, Ray workers for ``ray``), each with one numba thread; the workers are the
parallelism. A rollout does not depend on the thread count, so neither does any result:
both backends and any worker count give the same rows.

Files in ``--out``:

* ``results.jsonl``: one JSON object per finished job (or scored submission sequence),
  appended by the driver as each job finishes, flushed and fsync'ed. It is the record: the
  tables below are rebuilt from it after every run. A job already in it (same solver,
  scenario, seed, budget, suite name and version, scenario contents and solver settings)
  is not run again, so an interrupted run resumes where it stopped; a job key found twice
  in the file counts once (the first line wins). Every row read back is checked
  (:mod:`~optimizers.benchmark.leaderboard.row_checks`): a line that is not UTF-8 or not JSON (a
  crash mid-write), a row with a missing or mistyped field (a non-finite score, an unknown
  outcome...) and a forged row, whose sequence does not replay to its outcome, score and
  energy, are reported in one warning on stderr and skipped: never ranked.
* ``.lock``: held (``fcntl.flock``) for the whole run, so that a second run on the same
  ``--out`` stops at once (exit 2, naming the first one's pid) instead of running every
  job twice. ``--out`` and its files are checked writable before any job runs.
* ``leaderboard.md``: the overall ranking, then one table per scenario, then the package
  versions. See :func:`aggregate` and :func:`rank` for what the columns mean.
* ``leaderboard.csv``: one row per solver x scenario aggregate.
* ``leaderboard.json``: the aggregates, the ranking and the run's metadata.
* ``leaderboard.png``: each solver's mean score on each scenario divided by the best mean
  score there (log scale; 1 is the best solver).
* the report (:mod:`optimizers.benchmark.leaderboard.board_report`): the suite statistics of
  :mod:`optimizers.benchmark.rliable_stats` (a section of ``leaderboard.md``, key ``rliable`` of
  ``leaderboard.json``, ``leaderboard-rliable.png``, ``leaderboard-profiles.png``,
  ``leaderboard-improvement.png``), the anytime curves of :mod:`optimizers.benchmark.anytime` (key
  ``anytime``, ``anytime-evaluations.png``, ``anytime-time.png``) and ``leaderboard.html``,
  all of it on one self-contained page (:mod:`optimizers.benchmark.leaderboard.web_report`).

The robustness track (``--suite ua-robust-v1``, :mod:`optimizers.benchmark.suite_robust`): each
job's plan is also played on ``--heldout-models`` held-out true plants of its entry
(:func:`ua_env.evaluate_robustness`) and its row gains ``robust`` (successes, the Wilson
interval, E mean, CVaR-90 of the penalised score); the tables gain the columns "robust
success (95 % CI)", "robust E" and "CVaR-90", and ``leaderboard-robust.png`` plots the
success rate against the uncertainty level, one line per solver and plant. A solver's
``--solver-settings`` may hold ``"robust": {...}``, the options of its robust objective
(:mod:`optimizers.solvers.robust`), which then trains on the entry's plant and uncertainty.

The sweep track (``--suite ua-robust-v2``, :mod:`optimizers.benchmark.suite_robust_v2`):
each job's plan, or for a closed-loop entrant (``mpc``, ``ppo`` with a saved
``model_path``) its policy, is swept on the entry's grid by :func:`ua_env.robustness_sweep`
(RealAIGym's six criteria, held-out noise streams) and its row gains ``sweep`` (the
successes per criterion, level and parameter, the scores); rows are checked on read
(:mod:`~optimizers.benchmark.leaderboard.sweep_checks`: scores recomputed from the counts,
an open-loop plan swept again), the board ranks by the sweep score, and
``leaderboard.md`` / ``.html`` gain the solver x criterion tables and the sweep
command's figures in ``sweep-<entry>/`` (:mod:`~optimizers.benchmark.leaderboard.sweep_report`).

The tables show every row of ``results.jsonl`` that belongs to the suite (name, version and
scenario contents), so runs of other solvers into the same folder add up. If one solver
appears with several budgets or settings, each configuration is its own entry, labelled
e.g. ``ga[budget=300]`` or ``ga[population=20,generations=5]``.

Exit codes: 0 success; 1 some jobs failed (the others are written, rerun to retry); 2 bad
arguments, a bad submission, an ``--out`` that cannot be written or is in use, a write that
fails (a full disk), or a Ray address where no cluster answers (checked with a 10 s
timeout); 130 interrupted by Ctrl-C or SIGTERM (finished jobs are kept, the running
workers are killed). Pool workers never outlive the command: they die with it, however
it ends (:func:`~optimizers.benchmark.leaderboard.backends.run_local`).

Modules: :mod:`~optimizers.benchmark.leaderboard.jobs` (a job, running it, its key),
:mod:`~optimizers.benchmark.leaderboard.store` (``results.jsonl``),
:mod:`~optimizers.benchmark.leaderboard.backends`
(process pool, Ray), :mod:`~optimizers.benchmark.leaderboard.submission`,
:mod:`~optimizers.benchmark.leaderboard.stats` (aggregates and ranking),
:mod:`~optimizers.benchmark.leaderboard.report` (the tables and the plot) and
:mod:`optimizers.cli.leaderboard` (the command line); the library's names are importable
from here.
"""

from __future__ import annotations

# The names of the package's modules that users reach for, importable from here
# (``X as X``: re-exported, though not in __all__).
from optimizers.benchmark.leaderboard.backends import RAY_MISSING as RAY_MISSING
from optimizers.benchmark.leaderboard.backends import BackendError as BackendError
from optimizers.benchmark.leaderboard.backends import run_local as run_local
from optimizers.benchmark.leaderboard.backends import run_ray as run_ray
from optimizers.benchmark.leaderboard.jobs import (
    Job,
    run_job,
    warm_up,
)
from optimizers.benchmark.leaderboard.jobs import JobKey as JobKey
from optimizers.benchmark.leaderboard.jobs import canonical_json as canonical_json
from optimizers.benchmark.leaderboard.jobs import scenario_digest as scenario_digest
from optimizers.benchmark.leaderboard.report import format_ranking as format_ranking
from optimizers.benchmark.leaderboard.report import render_markdown as render_markdown
from optimizers.benchmark.leaderboard.report import write_outputs
from optimizers.benchmark.leaderboard.report import write_plot as write_plot
from optimizers.benchmark.leaderboard.stats import (
    aggregate,
    rank,
    t_quantile_975,
)
from optimizers.benchmark.leaderboard.store import RESULTS_FILE as RESULTS_FILE
from optimizers.benchmark.leaderboard.store import ResultsLog
from optimizers.benchmark.leaderboard.store import row_key as row_key
from optimizers.benchmark.leaderboard.submission import SUBMISSION_NAME as SUBMISSION_NAME
from optimizers.benchmark.leaderboard.submission import SubmissionError as SubmissionError
from optimizers.benchmark.leaderboard.submission import (
    load_submission,
    score_submission,
)

__all__ = [
    "Job",
    "ResultsLog",
    "aggregate",
    "load_submission",
    "rank",
    "run_job",
    "score_submission",
    "t_quantile_975",
    "warm_up",
    "write_outputs",
]

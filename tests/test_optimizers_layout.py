"""The shape of the ``optimizers`` package: the public names at their documented places,
the console scripts' targets, and no module past the size the docs promise."""

from __future__ import annotations

import importlib
from pathlib import Path

import pytest

from optimizers.packaged_toml import read_toml

REPO_ROOT = Path(__file__).resolve().parents[1]

#: The names each module exported before ppo.py and leaderboard.py became packages.
PPO_NAMES = (
    "ALGOS DEFAULT_ENV_ID Policy PPOSettings PPOSolver RANDOM_ENV_ID RolloutCheckpoint "
    "RunMismatch ScoreRewardTransform TrainResult VALIDATION_LAYOUT_SEED_BASE evaluate_layouts "
    "is_random_id latest_checkpoint limited_threads load_hyperparams load_policy "
    "make_eval_env make_training_env read_eval_curve rollout_policy save_policy train"
).split()
LEADERBOARD_NAMES = (
    "Job ResultsLog aggregate build_parser load_submission main parse_args rank run_job "
    "score_submission t_quantile_975 warm_up write_outputs RESULTS_FILE DEFAULT_BUDGET "
    "DEFAULT_SEEDS DEFAULT_OUT EXCLUDED_BY_DEFAULT RAY_MISSING SUBMISSION_NAME JobKey "
    "canonical_json scenario_digest row_key run_local run_ray BackendError SubmissionError "
    "load_submission render_markdown write_plot format_ranking parse_seeds"
).split()


@pytest.mark.parametrize(
    ("module", "names"),
    [
        ("optimizers", ["Problem", "SolveResult", "Solver", "available_solvers", "get_solver",
                        "register_solver"]),
        ("optimizers.ppo", PPO_NAMES),
        ("optimizers.leaderboard", LEADERBOARD_NAMES),
        ("optimizers.replay", ["ReplayError", "load_result", "main", "replay"]),
        ("optimizers.figures", ["plot_convergence", "plot_eval_curve"]),
        ("optimizers.train_ppo", ["build_parser", "main", "parse_args", "plot_eval_curve"]),
    ],
)  # fmt: skip
def test_public_names_stay_where_they_were(module, names):
    mod = importlib.import_module(module)
    missing = [name for name in names if not hasattr(mod, name)]
    assert not missing, f"{module} lacks {missing}"
    assert set(getattr(mod, "__all__", ())) <= set(dir(mod))


def test_the_optimizers_package_exports_what_it_did():
    import optimizers

    assert sorted(optimizers.__all__) == [
        "Problem", "SolveResult", "Solver", "available_solvers", "get_solver", "register_solver",
    ]  # fmt: skip


def test_console_scripts_point_at_callables():
    scripts = read_toml(REPO_ROOT / "pyproject.toml")[0]["project"]["scripts"]
    assert scripts["ua-replay"] == "optimizers.replay:main"
    for name, target in scripts.items():
        module, _, attribute = target.partition(":")
        assert callable(getattr(importlib.import_module(module), attribute)), name


def test_no_module_over_500_lines():
    """docs/architecture.md: no module over ~500 lines (none is excused in optimizers)."""
    sizes = {
        str(path.relative_to(REPO_ROOT)): len(path.read_text(encoding="utf-8").splitlines())
        for path in (REPO_ROOT / "optimizers").rglob("*.py")
    }
    assert sizes and all(n <= 500 for n in sizes.values()), {
        p: n for p, n in sizes.items() if n > 500
    }

"""The shape of the ``optimizers`` package: the public names at their documented places, the
old (deprecated) import paths still working, the console scripts' targets, the rooms' import
rules (docs/architecture.md) read from the source with ``ast``, and no module past the size the
docs promise."""

from __future__ import annotations

import ast
import importlib
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

import optimizers
from optimizers.common.packaged_toml import read_toml

REPO_ROOT = Path(__file__).resolve().parents[1]

#: The names each module exported before ppo.py and leaderboard.py became packages.
PPO_NAMES = (
    "ALGOS DEFAULT_ENV_ID Policy PPOSettings PPOSolver RANDOM_ENV_ID RolloutCheckpoint "
    "RunMismatch ScoreRewardTransform TrainResult VALIDATION_LAYOUT_SEED_BASE evaluate_layouts "
    "is_random_id latest_checkpoint limited_threads load_hyperparams load_policy "
    "make_eval_env make_training_env read_eval_curve rollout_policy save_policy train"
).split()
LEADERBOARD_LIBRARY_NAMES = (
    "Job ResultsLog aggregate load_submission rank run_job score_submission t_quantile_975 "
    "warm_up write_outputs RESULTS_FILE RAY_MISSING SUBMISSION_NAME JobKey canonical_json "
    "scenario_digest row_key run_local run_ray BackendError SubmissionError render_markdown "
    "write_plot format_ranking"
).split()
TORQUE_LAYOUT_NAMES = [
    "TORQUE_LAYOUTS_ENV_ID", "TorqueLayoutEnv", "layout_torque_scenario", "play_torque_layouts",
]  # fmt: skip
LEADERBOARD_COMMAND_NAMES = (
    "build_parser main parse_args DEFAULT_BUDGET DEFAULT_SEEDS DEFAULT_OUT EXCLUDED_BY_DEFAULT "
    "parse_seeds"
).split()


@pytest.mark.parametrize(
    ("module", "names"),
    [
        ("optimizers", ["Problem", "SolveResult", "Solver", "available_solvers", "get_solver",
                        "register_solver"]),
        ("optimizers.solvers.ppo", PPO_NAMES),
        ("optimizers.benchmark.leaderboard", LEADERBOARD_LIBRARY_NAMES),
        ("optimizers.cli.leaderboard", LEADERBOARD_COMMAND_NAMES),
        # The deprecated paths offer what they did (docs/architecture.md, "Moved modules").
        ("optimizers.ppo", PPO_NAMES),
        ("optimizers.leaderboard", LEADERBOARD_LIBRARY_NAMES + LEADERBOARD_COMMAND_NAMES),
        ("optimizers.replay", ["ReplayError", "load_result", "main", "replay"]),
        ("optimizers.figures", ["plot_convergence", "plot_eval_curve"]),
        ("optimizers.train_ppo", ["build_parser", "main", "parse_args", "plot_eval_curve"]),
        ("optimizers.cli.replay", ["ReplayError", "load_result", "main", "replay"]),
        ("ua_env.viz.run_figures", ["plot_convergence", "plot_eval_curve"]),
        ("optimizers.cli.train_ppo", ["build_parser", "main", "parse_args", "plot_eval_curve"]),
        # SAC's trainer is a solvers package, its command only the command; the torque env
        # on random layouts lives in common, and its old datasets path (the entry point
        # that datasets written before the move record) gives it still.
        ("optimizers.solvers.sac", ["SACSettings", "layout_training_env", "play_deterministic",
                                    "play_layouts", "train_sac"]),
        ("optimizers.cli.sac", ["main"]),
        ("optimizers.common.torque_layouts", TORQUE_LAYOUT_NAMES),
        ("optimizers.datasets.torque_layouts", TORQUE_LAYOUT_NAMES),
    ],
)  # fmt: skip
def test_public_names_stay_where_they_were(module, names):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        mod = importlib.import_module(module)
    missing = [name for name in names if not hasattr(mod, name)]
    assert not missing, f"{module} lacks {missing}"
    assert set(getattr(mod, "__all__", ())) <= set(dir(mod))


def test_the_sac_command_holds_no_trainer():
    import optimizers.cli.sac as command
    import optimizers.common.torque_layouts as common
    import optimizers.datasets.torque_layouts as old
    import optimizers.solvers.sac as sac

    assert command.__all__ == ["main"] and command.train_sac is sac.train_sac
    assert not [n for n, v in vars(command).items()
                if callable(v) and getattr(v, "__module__", "") == command.__name__
                and n not in ("main", "_parser", "_layout_figures")]  # fmt: skip
    assert old.TorqueLayoutEnv is common.TorqueLayoutEnv


def test_the_optimizers_package_exports_what_it_did():
    import optimizers

    assert sorted(optimizers.__all__) == [
        "Problem", "SolveResult", "Solver", "available_solvers", "get_solver", "register_solver",
    ]  # fmt: skip


def test_console_scripts_point_at_callables():
    scripts = read_toml(REPO_ROOT / "pyproject.toml")[0]["project"]["scripts"]
    assert scripts["ua-replay"] == "optimizers.cli.replay:main"
    for name, target in scripts.items():
        module, _, attribute = target.partition(":")
        assert callable(getattr(importlib.import_module(module), attribute)), name


@pytest.mark.parametrize("old", sorted(optimizers.MOVED))
def test_an_old_path_is_the_new_module_with_a_deprecation_warning(old):
    new = optimizers.moved_to(old)
    sys.modules.pop(old, None)
    with pytest.warns(DeprecationWarning, match=f"{old} is deprecated"):
        module = importlib.import_module(old)
    if len(new) == 1:
        assert module is importlib.import_module(new[0])
    else:  # the old package offered the names of its library and its command
        for source in map(importlib.import_module, new):
            shared = [n for n in getattr(source, "__all__", ()) if not n.startswith("_")]
            assert shared and all(getattr(module, n) is getattr(source, n) for n in shared)


def test_a_submodule_of_a_moved_package_follows_it():
    with pytest.warns(DeprecationWarning):
        from optimizers.ppo.envs import make_training_env
    from optimizers.solvers.ppo.envs import make_training_env as new

    assert make_training_env is new
    assert optimizers.moved_to("optimizers.ppo.weights") == ("optimizers.solvers.ppo.weights",)
    assert optimizers.moved_to("optimizers.solvers.ga") is None


@pytest.mark.parametrize(
    "old", ["optimizers.ppo.selection", "optimizers.leaderboard", "optimizers.train_ga"]
)
def test_an_old_module_command_still_runs(old):
    done = subprocess.run(
        [sys.executable, "-m", old, "--help"], capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr
    assert "usage:" in done.stdout


#: The rooms of optimizers and what each may import (docs/architecture.md): a room imports
#: ua_env, itself and the rooms listed, nothing above it.
MAY_IMPORT = {
    "common": set(),
    "solvers": {"common"},
    "benchmark": {"common", "solvers"},
    "cli": {"common", "solvers", "benchmark"},
    # expert datasets and behaviour cloning: a command over the solvers' plans, the
    # benchmark's layout sets and cli's argument parsing, above them all
    "datasets": {"common", "solvers", "benchmark", "cli"},
}
PACKAGE = REPO_ROOT / "optimizers"


def _module_name(path: Path) -> str:
    parts = path.relative_to(REPO_ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {_module_name(p): p for p in PACKAGE.rglob("*.py")}


def _imports(path: Path) -> set[str]:
    """The modules ``path`` imports at run time (inside functions too; not under
    ``if TYPE_CHECKING:``), from-imports resolved to modules where they name one."""
    found: set[str] = set()

    def visit(node: ast.AST) -> None:
        if isinstance(node, ast.If) and getattr(node.test, "id", None) == "TYPE_CHECKING":
            return
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            # ``from pkg import module`` imports the module (its package only runs first).
            names = [f"{node.module}.{alias.name}" for alias in node.names]
            modules = [name for name in names if name in MODULES]
            found.update(modules or [node.module])
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(ast.parse(path.read_text(encoding="utf-8")))
    return found


GRAPH = {
    name: {m for m in _imports(path) if m in MODULES and m != name}
    for name, path in MODULES.items()
}


def _room(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else None


def test_the_root_holds_only_the_package_init():
    assert sorted(p.name for p in PACKAGE.glob("*.py")) == ["__init__.py"]
    rooms = sorted(p.name for p in PACKAGE.iterdir() if (p / "__init__.py").is_file())
    assert rooms == sorted(MAY_IMPORT)


def test_no_import_loops_in_optimizers():
    state: dict[str, int] = {}

    def visit(node: str, path: list[str]) -> list[str] | None:
        state[node] = 1
        for nxt in sorted(GRAPH[node]):
            if state.get(nxt) == 1:
                return path[path.index(nxt) :] + [nxt] if nxt in path else [node, nxt]
            if nxt not in state and (found := visit(nxt, [*path, nxt])):
                return found
        state[node] = 2
        return None

    for node in sorted(GRAPH):
        if node not in state:
            cycle = visit(node, [node])
            assert cycle is None, "import loop: " + " -> ".join(cycle)


def test_the_loop_finder_finds_a_loop(monkeypatch):
    # The finder above, on a graph with a loop (so that the test can fail).
    monkeypatch.setitem(GRAPH, "optimizers.common", {"optimizers.cli"})
    monkeypatch.setitem(GRAPH, "optimizers.cli", {"optimizers.common"})
    with pytest.raises(AssertionError, match="import loop"):
        test_no_import_loops_in_optimizers()


@pytest.mark.parametrize("module", sorted(m for m in MODULES if _room(m)))
def test_each_room_imports_only_the_rooms_below_it(module):
    room = _room(module)
    above = {
        _room(m) for m in GRAPH[module] if _room(m) and _room(m) not in MAY_IMPORT[room] | {room}
    }
    assert not above, f"{module} ({room}) imports {sorted(above)}"
    assert "optimizers" not in GRAPH[module], f"{module} imports the package root"


def test_ua_env_never_imports_optimizers():
    for path in (REPO_ROOT / "ua_env").rglob("*.py"):
        assert not {m for m in _imports(path) if m.split(".")[0] == "optimizers"}, path


def test_no_private_name_is_imported_across_modules():
    private = []
    for name, path in MODULES.items():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] in (
                "optimizers",
                "ua_env",
            ):
                private += [f"{name}: {a.name}" for a in node.names if a.name.startswith("_")]
    assert not private, private


def test_no_module_over_500_lines():
    """docs/architecture.md: no module over ~500 lines (none is excused in optimizers)."""
    sizes = {
        str(path.relative_to(REPO_ROOT)): len(path.read_text(encoding="utf-8").splitlines())
        for path in (REPO_ROOT / "optimizers").rglob("*.py")
    }
    assert sizes and all(n <= 500 for n in sizes.values()), {
        p: n for p, n in sizes.items() if n > 500
    }

"""How well PPO's policies follow the planner they clone (docs/rl.md, "What demonstrations
bought"): three probes of the random id's recipe, on the validation and training layouts
only (the held-out ones are :mod:`bench_ppo`'s, scored once).

(a) ``--validation MODEL [MODEL ...]``: each saved policy on the 100 validation layouts
    (seeds 20 000 .. 20 099, the ones training picks its checkpoints on) against
    ``receding``'s plans of them (budget 2 000, seed 0; planned once and kept in
    ``--out``): layouts completed, and the ratio of mean E on the layouts both completed.
    This is the figure recipe changes were chosen on.
(b) ``--fit MODEL --layouts START:COUNT``: the policy on the training layouts of that
    range that the demonstration set holds, against the set's own plans: how many it
    completes, how many it plays the planner's sequence on, and its E ratio.
(c) ``--clone 64,64 --steps 20000``: behaviour cloning alone of the set (a fresh
    network of those widths, Adam at 1e-3, mini-batches of 256, the observations
    normalised by the set's own statistics): the share of the set's PSCs it predicts, and
    the validation layouts it completes.

``--demonstrations FILE`` names the set of (b) and (c) (default: the packaged one).

    PYTHONPATH=$PWD python benchmarks/probe_cloning.py --validation runs/X/seed0/best_model.pt
    PYTHONPATH=$PWD python benchmarks/probe_cloning.py --fit runs/X/seed0/best_model.pt \\
        --layouts 44000:300
    PYTHONPATH=$PWD python benchmarks/probe_cloning.py --clone 64,64 --steps 20000
"""

from __future__ import annotations

import json
import statistics
from pathlib import Path

import numpy as np

from optimizers.cli.args import OneLineErrorParser, positive_int
from optimizers.cli.plan_demonstrations import plan_layout, seed_range
from optimizers.solvers.ppo.demonstrations import (
    Demonstrations,
    demonstration_pairs,
    read_demonstrations,
)
from optimizers.solvers.ppo.policy import Policy, evaluate_layouts, load_policy
from optimizers.solvers.ppo.settings import VALIDATION_LAYOUT_SEEDS

VALIDATION = VALIDATION_LAYOUT_SEEDS
PACKAGED = (
    Path(__file__).resolve().parents[1]
    / "optimizers/solvers/ppo/demonstration_sets/random-layouts.toml"
)


def energy_ratio(rows: list[dict], reference: dict[int, dict]) -> tuple[float, int]:
    """The ratio of mean E over the layouts both completed, and their number."""
    both = [r for r in rows if r["outcome"] == "completed"
            and reference[r["layout_seed"]]["outcome"] == "completed"]  # fmt: skip
    mean = statistics.fmean(r["energy"] for r in both)
    return mean / statistics.fmean(reference[r["layout_seed"]]["energy"] for r in both), len(both)


def receding_plans(out: Path) -> dict[int, dict]:
    """``receding``'s plans of the validation layouts, planned once into ``out``."""
    cache = out / "validation-receding.json"
    if cache.is_file():
        return {int(seed): plan for seed, plan in json.loads(cache.read_text()).items()}
    plans = {}
    for seed in VALIDATION:
        _, sequence, outcome, energy = plan_layout(("paper", seed, 2000))
        plans[seed] = {"sequence": sequence, "outcome": outcome, "energy": energy}
    out.mkdir(parents=True, exist_ok=True)
    cache.write_text(json.dumps(plans))
    return plans


def probe_validation(models: list[str], out: Path) -> None:
    plans = receding_plans(out)
    done = sum(p["outcome"] == "completed" for p in plans.values())
    print(f"(a) 100 validation layouts; receding (budget 2000) completes {done}")
    for model in models:
        rows = evaluate_layouts(load_policy(model), VALIDATION)["rows"]
        ratio, both = energy_ratio(rows, plans)
        completed = sum(r["outcome"] == "completed" for r in rows)
        print(f"    {model}: completed {completed}/100, E / receding's {ratio:.4f} on {both}")


def probe_fit(model: str, layouts: range, demos: Demonstrations) -> None:
    plans = {seed: {"sequence": sequence, "outcome": "completed", "energy": demos.energies[seed]}
             for seed, sequence in demos.layouts
             if seed in layouts and seed in demos.energies}  # fmt: skip
    rows = evaluate_layouts(load_policy(model), sorted(plans))["rows"]
    same = sum(r["sequence"] == " ".join(map(str, plans[r["layout_seed"]]["sequence"]))
               for r in rows)  # fmt: skip
    ratio, both = energy_ratio(rows, plans)
    print(f"(b) {model} on the {len(rows)} layouts of the set in {layouts.start}.."
          f"{layouts.stop - 1}: completed {both}, the planner's sequence on {same}, "
          f"E / the plans' {ratio:.4f}")  # fmt: skip


def probe_clone(widths: list[int], steps: int, demos: Demonstrations) -> None:
    import torch

    from optimizers.solvers.ppo.weights import ObsNormalizer, build_policy

    torch.manual_seed(0)
    observations, actions = demonstration_pairs(demos)
    normalizer = ObsNormalizer(observations.mean(0), observations.var(0), 10.0, 1e-8)
    x = torch.as_tensor(normalizer.normalize_obs(observations))
    y = torch.as_tensor(np.array(actions))  # a copy: the pairs are read-only
    network = {"obs_dim": x.shape[1], "n_actions": int(y.max()) + 1, "net_arch": widths,
               "activation": "tanh"}  # fmt: skip
    policy = build_policy("maskable", network, Path(demos.source))
    policy.set_training_mode(True)
    optimizer = torch.optim.Adam(policy.parameters(), lr=1e-3)
    rng = np.random.default_rng(0)
    for _ in range(steps):
        rows = torch.as_tensor(rng.integers(len(y), size=256))
        loss = -policy.get_distribution(x[rows]).log_prob(y[rows]).mean()
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    policy.set_training_mode(False)
    with torch.no_grad():
        fit = (policy.get_distribution(x).distribution.probs.argmax(1) == y).float().mean()
    summary = evaluate_layouts(Policy(policy, "maskable", normalizer), VALIDATION)
    print(
        f"(c) cloning alone, {widths}, {steps} steps of 256: {float(fit):.1%} of the set's "
        f"{len(y)} PSCs predicted; validation completed {summary['success_rate']:.0%}"
    )


def main() -> None:
    parser = OneLineErrorParser(description=__doc__.splitlines()[0])
    parser.add_argument("--validation", nargs="+", metavar="MODEL")
    parser.add_argument("--fit", metavar="MODEL")
    parser.add_argument("--layouts", type=seed_range, default=range(44_000, 44_300))
    parser.add_argument("--clone", metavar="WIDTHS", help="layer widths, say 64,64")
    parser.add_argument("--steps", type=positive_int, default=20_000)
    parser.add_argument("--demonstrations", type=Path, default=PACKAGED, metavar="FILE")
    parser.add_argument("--out", type=Path, default=Path("runs/probe-cloning"))
    args = parser.parse_args()
    if not (args.validation or args.fit or args.clone):
        parser.error("give --validation, --fit or --clone")
    demos = None
    if args.fit or args.clone:
        try:
            demos = read_demonstrations(args.demonstrations)
        except (ValueError, OSError) as exc:
            parser.error(f"--demonstrations: {exc}")
    try:  # every argument checked before any probe starts
        widths = [int(w) for w in args.clone.split(",")] if args.clone else []
    except ValueError:
        parser.error(f"--clone takes layer widths such as 64,64, got {args.clone!r}")
    if args.validation:
        probe_validation(args.validation, args.out)
    if args.fit:
        probe_fit(args.fit, args.layouts, demos)
    if widths:
        probe_clone(widths, args.steps, demos)


if __name__ == "__main__":
    main()

"""A demonstration set of plants for the robust id: a plan replayed on training plants.

    python -m optimizers.datasets.plant_demonstrations \\
        ua-robust-v2:middle-circle-physical --plants 200 --seed 0 \\
        --out optimizers/solvers/ppo/demonstration_sets/middle-circle-plants.toml --force

The plan is the entry's best-known sequence. It is replayed on ``--plants`` training
plants of ``UnderactuatedAvoidRobust-v0`` on the entry's scenario (the seeds drawn as a
reset draws them, from the generator of ``--seed``: all at or above
``TRAINING_PLANT_SEED_MIN``, so no validation or held-out plant); the plants on which it
reaches the goal make the set (a replay that misses would teach the miss). The set's
``base`` is the entry, ``"SUITE:ID"``; its ``energy`` the replay's E. What it is for:
docs/robustness.md, "Domain-randomised PPO". The file is written with one plan a line
(:mod:`optimizers.common.toml_rows`); an existing ``--out`` is replaced only with
``--force``, and every argument is checked before the first replay.
"""

from __future__ import annotations

import sys

import numpy as np

from optimizers.common.arguments import OneLineErrorParser, int_at_most, output_path
from optimizers.common.toml_rows import array_of_tables
from ua_env.envs.env import UnderactuatedAvoidEnv
from ua_env.envs.plant_draws import draw_plant_seed
from ua_env.io.atomic import atomic_write_text
from ua_env.io.outdir import check_new_file

__all__ = ["main", "plant_demonstrations"]

ROBUST_ID = "UnderactuatedAvoidRobust-v0"
#: The most plants one call replays: each is an episode of the physical plant (a few
#: hundredths of a second), so this is minutes of work; more is a typo.
MAX_PLANTS = 10_000


def plant_demonstrations(entry: str, plants: int, seed: int) -> dict:
    """The set (as the TOML table) of ``entry``'s best-known plan on ``plants`` training
    plants drawn from the generator of ``seed``: the plants on which it reaches the goal."""
    from optimizers.benchmark import suite_entry
    from optimizers.common.entries import split_entry
    from optimizers.solvers.ppo.envs import id_scenario

    chosen = suite_entry(*split_entry(entry))
    scenario = id_scenario(ROBUST_ID, chosen.scenario)
    best = chosen.best_known
    if best is None:
        raise ValueError(f"entry {entry!r} has no best-known plan")
    sequence = [int(c) for c in best.sequence]
    env = UnderactuatedAvoidEnv(scenario, random_plants=True)
    rng = np.random.default_rng(seed)
    rows = []
    for _ in range(plants):
        plant_seed = draw_plant_seed(rng)
        env.reset(options={"plant_seed": plant_seed})
        for psc in sequence:
            _, _, terminated, truncated, info = env.step(psc)
            if terminated or truncated:
                break
        if info.get("is_success"):
            rows.append({"plant_seed": plant_seed, "sequence": sequence,
                         "energy": float(info["total_energy"])})  # fmt: skip
    if not rows:
        raise ValueError(f"the best-known plan of {entry!r} reaches the goal on none of "
                         f"{plants} training plants")  # fmt: skip
    return {"base": entry, "plants": rows}


def main(argv: list[str] | None = None) -> int:
    parser = OneLineErrorParser(prog="python -m optimizers.datasets.plant_demonstrations",
                                description=__doc__.splitlines()[0])  # fmt: skip
    parser.add_argument("entry", help="SUITE:ID, e.g. ua-robust-v2:middle-circle-physical")
    plants = int_at_most(MAX_PLANTS, "each plant is one replayed episode")
    parser.add_argument("--plants", type=plants, default=200, help="training plants to replay on")
    parser.add_argument("--seed", type=int, default=0, help="seed of the plant seeds' generator")
    parser.add_argument("--out", type=output_path, required=True, help="the set's TOML file")
    parser.add_argument("--force", action="store_true", help="replace an existing --out")
    args = parser.parse_args(argv)
    try:
        check_new_file(args.out, label="--out", force=args.force)
        table = plant_demonstrations(args.entry, args.plants, args.seed)
    except (ValueError, OSError) as exc:
        parser.error(str(exc))
    atomic_write_text(args.out, array_of_tables({"base": table["base"]}, "plants", table["plants"]))
    print(f"{len(table['plants'])} of {args.plants} plants reached the goal; wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

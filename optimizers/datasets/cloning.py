"""Behaviour cloning from the expert datasets (:mod:`optimizers.datasets.expert`), scored on
the held-out layouts of ``UnderactuatedAvoidRandom-v0``.

A small torch MLP learns the expert's action from the observation, by supervised learning on
the (observation, action) pairs of a dataset read through :func:`minari.load_dataset`:

* **PSC** dataset: a classifier (cross-entropy on the PSC index); it acts by the most likely
  PSC among those the env admits (``action_masks()``), and is scored as every PSC policy is,
  by :func:`optimizers.solvers.ppo.policy.evaluate_layouts` (each held-out layout's sequence
  replayed by :func:`ua_env.simulate`);
* **torque** dataset: a regressor of the motor torques (mean squared error on the torques
  divided by the motor limits; a ``tanh`` output scaled to the limits, so no action leaves
  the box), played in the dataset's own env (its recorded env spec) on each held-out layout.

The observations are standardised with the training pairs' mean and standard deviation. A
run is seeded (the network's initial weights and the mini-batch order) and uses one torch
thread. The summary of a run gives the reached-goal rate with its Wilson interval, and the
energy against ``receding``'s plan of each layout (the plan stored in the held-out set's
feasibility file, :mod:`optimizers.benchmark.layout_feasibility`) on the layouts the policy
brings to the goal: the ratio of the sums of E.

Command (the folder is ``ua-datasets``'s ``--out``)::

    python -m optimizers.datasets.cloning --datasets runs/datasets --kind psc --seeds 0,1,2
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from optimizers.datasets.expert import DATASETS, minari_root

__all__ = [
    "ClonedPolicy",
    "CloningSettings",
    "dataset_pairs",
    "evaluate_cloned",
    "load_expert_dataset",
    "main",
    "train_cloning",
]


@dataclasses.dataclass(frozen=True)
class CloningSettings:
    """Hyperparameters of one cloning run.

    Attributes:
        hidden: the MLP's hidden layer widths (ReLU between them).
        epochs: passes over the training pairs.
        batch_size: pairs per gradient step.
        learning_rate: Adam's step size.
        seed: seeds the initial weights and the mini-batch order.
    """

    hidden: tuple[int, ...] = (256, 256)
    epochs: int = 100
    batch_size: int = 256
    learning_rate: float = 1e-3
    seed: int = 0

    def __post_init__(self):
        if not self.hidden or any(int(w) < 1 for w in self.hidden):
            raise ValueError(f"hidden must be positive layer widths, got {self.hidden!r}")
        for name in ("epochs", "batch_size"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)!r}")
        if not self.learning_rate > 0:
            raise ValueError(f"learning_rate must be > 0, got {self.learning_rate!r}")


def load_expert_dataset(datasets_dir: str | Path, kind: str):
    """The dataset ``kind`` (``"psc"`` or ``"torque"``) that ``ua-datasets --out
    datasets_dir`` wrote, through :func:`minari.load_dataset` (local only)."""
    import minari

    from optimizers.datasets.command import MINARI_FOLDER

    if kind not in DATASETS:
        raise ValueError(f"kind must be one of {sorted(DATASETS)}, got {kind!r}")
    root = Path(datasets_dir) / MINARI_FOLDER
    if not (root / DATASETS[kind]).is_dir():
        raise FileNotFoundError(f"no {kind} dataset in {datasets_dir} (no {root / DATASETS[kind]})")
    with minari_root(root):
        return minari.load_dataset(DATASETS[kind])


def dataset_pairs(dataset) -> tuple[np.ndarray, np.ndarray]:
    """Every (observation, action) pair of a loaded dataset: the observation each action
    was taken at (an episode's last observation has none), as float32 ``(N, d)`` and the
    actions ``(N,)`` int64 or ``(N, m)`` float32."""
    observations, actions = [], []
    for episode in dataset.iterate_episodes():
        observations.append(np.asarray(episode.observations[:-1], dtype=np.float32))
        actions.append(np.asarray(episode.actions))
    obs, act = np.concatenate(observations), np.concatenate(actions)
    return obs, act.astype(np.int64 if act.dtype.kind in "iu" else np.float32)


class ClonedPolicy:
    """A cloned policy: the network, the observation statistics and what it outputs.

    ``kind`` ``"psc"``: :meth:`act` (the most likely admitted PSC) serves
    :func:`~optimizers.solvers.ppo.policy.evaluate_layouts`; ``"torque"``: :meth:`act`
    returns the motor torques, ``limits`` times the network's ``tanh`` output.
    """

    def __init__(self, net, mean: np.ndarray, std: np.ndarray, kind: str, limits=None):
        self.net = net
        self.mean = np.asarray(mean, dtype=np.float32)
        self.std = np.asarray(std, dtype=np.float32)
        self.kind = kind
        self.limits = None if limits is None else np.asarray(limits, dtype=np.float32)

    def check_fits(self, obs_dim: int, where: str = "the env") -> None:
        """A one-line ``ValueError`` unless the policy observes ``obs_dim`` numbers, as
        ``where`` gives them (what :func:`~optimizers.solvers.ppo.policy.evaluate_layouts`
        asks of every policy)."""
        if int(obs_dim) != self.mean.size:
            raise ValueError(
                f"the cloned policy observes {self.mean.size} numbers, {where} gives "
                f"{int(obs_dim)}: it was trained on an arm of other joints"
            )

    def _forward(self, observations: np.ndarray) -> np.ndarray:
        import torch

        obs = (np.asarray(observations, dtype=np.float32) - self.mean) / self.std
        with torch.no_grad():
            return self.net(torch.as_tensor(obs)).numpy()

    def act(self, observation: np.ndarray, mask: np.ndarray | None = None):
        out = self._forward(observation[None])[0]
        if self.kind == "torque":
            return (np.tanh(out) * self.limits).astype(np.float32)
        if mask is not None:
            out = np.where(np.asarray(mask, dtype=bool), out, -np.inf)
        return int(np.argmax(out))


def _mlp(n_in: int, n_out: int, hidden: Sequence[int]):
    import torch

    layers, width = [], n_in
    for w in hidden:
        layers += [torch.nn.Linear(width, int(w)), torch.nn.ReLU()]
        width = int(w)
    layers.append(torch.nn.Linear(width, n_out))
    return torch.nn.Sequential(*layers)


def train_cloning(observations: np.ndarray, actions: np.ndarray, action_space,
                  settings: CloningSettings = CloningSettings()) -> tuple[ClonedPolicy, list]:  # noqa: B008  # fmt: skip
    """Fit a policy to the pairs (see the module docstring) on one torch thread: the
    :class:`ClonedPolicy` and the mean training loss of every epoch."""
    import torch
    from gymnasium import spaces

    from optimizers.solvers.ppo.models import limited_threads

    discrete = isinstance(action_space, spaces.Discrete)
    kind = "psc" if discrete else "torque"
    obs = np.asarray(observations, dtype=np.float32)
    if len(obs) == 0 or len(obs) != len(actions):
        raise ValueError(f"need as many observations as actions, got {len(obs)}, {len(actions)}")
    mean, std = obs.mean(axis=0), obs.std(axis=0)
    std = np.where(std > 1e-6, std, 1.0).astype(np.float32)  # constant entries stay as they are
    limits = None if discrete else np.asarray(action_space.high, dtype=np.float32)
    with limited_threads(1):
        torch.manual_seed(settings.seed)
        n_out = int(action_space.n) if discrete else int(action_space.shape[0])
        net = _mlp(obs.shape[1], n_out, settings.hidden)
        optimizer = torch.optim.Adam(net.parameters(), lr=settings.learning_rate)
        x = torch.as_tensor((obs - mean) / std)
        if discrete:
            y = torch.as_tensor(np.asarray(actions, dtype=np.int64))
            loss_fn = torch.nn.CrossEntropyLoss()
        else:
            y = torch.as_tensor(np.asarray(actions, dtype=np.float32) / limits)
            mse = torch.nn.MSELoss()

            def loss_fn(out, target):
                return mse(torch.tanh(out), target)

        rng = np.random.default_rng(settings.seed)
        losses = []
        for _ in range(settings.epochs):
            order = torch.as_tensor(rng.permutation(len(obs)))
            total = 0.0
            for start in range(0, len(obs), settings.batch_size):
                rows = order[start : start + settings.batch_size]
                loss = loss_fn(net(x[rows]), y[rows])
                optimizer.zero_grad()
                loss.backward()
                optimizer.step()
                total += loss.item() * len(rows)
            losses.append(total / len(obs))
    net.eval()
    return ClonedPolicy(net, mean, std, kind, limits), losses


def evaluate_cloned(policy: ClonedPolicy, seeds: Sequence[int], *, env=None) -> dict[str, Any]:
    """``policy`` on the layouts ``seeds``: per-layout rows and the summary (reached-goal
    rate and its 95 % Wilson interval, completion rate, and E over ``receding``'s on the
    layouts reached, with ``receding``'s plan from the held-out feasibility file). A torque
    policy needs ``env``, the dataset's recovered env."""
    from optimizers.benchmark.layout_scores import summarize_layout_rows
    from optimizers.common.torque_layouts import play_torque_layouts
    from optimizers.solvers.ppo.policy import evaluate_layouts

    if policy.kind == "psc":
        rows = evaluate_layouts(policy, seeds)["rows"]
    else:
        if env is None:
            raise ValueError("a torque policy is evaluated in its dataset's env: pass env")
        rows = play_torque_layouts(policy.act, env, seeds)
    return {**summarize_layout_rows(rows, "heldout"), "rows": rows}


def _seeds(text: str) -> list[int]:
    try:
        seeds = [int(s) for s in text.split(",") if s.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"give seeds as 0,1,2, got {text!r}") from None
    if not seeds or min(seeds) < 0 or len(set(seeds)) < len(seeds):
        raise argparse.ArgumentTypeError(f"give distinct seeds >= 0, got {text!r}")
    return seeds


def main(argv: list[str] | None = None) -> int:
    from optimizers.cli.args import OneLineErrorParser, output_path, positive_int
    from ua_env.scenarios.layouts import HELDOUT_LAYOUT_SEEDS_V2

    parser = OneLineErrorParser(
        prog="python -m optimizers.datasets.cloning",
        description="Behaviour cloning from an expert dataset, scored on held-out layouts.",
    )
    parser.add_argument("--datasets", required=True, type=Path,
                        help="the folder ua-datasets wrote (its --out)")  # fmt: skip
    parser.add_argument("--kind", choices=sorted(DATASETS), default="psc")
    parser.add_argument("--seeds", type=_seeds, default=[0], help="training seeds, e.g. 0,1,2")
    parser.add_argument("--epochs", type=positive_int, default=CloningSettings.epochs)
    parser.add_argument("--batch-size", type=positive_int, default=CloningSettings.batch_size)
    parser.add_argument("--heldout", type=positive_int, default=len(HELDOUT_LAYOUT_SEEDS_V2),
                        help="score on the first N held-out layouts (default all 100)")  # fmt: skip
    parser.add_argument("--out", type=output_path, help="write the summary here (JSON)")
    args = parser.parse_args(argv)
    if args.heldout > len(HELDOUT_LAYOUT_SEEDS_V2):
        parser.error(f"--heldout is at most {len(HELDOUT_LAYOUT_SEEDS_V2)}, got {args.heldout}")
    try:
        if args.out is not None:
            from ua_env.io.outdir import check_writable_file

            check_writable_file(args.out, label="--out")
        dataset = load_expert_dataset(args.datasets, args.kind)
        observations, actions = dataset_pairs(dataset)
    except (ValueError, FileNotFoundError, OSError) as exc:
        parser.error(str(exc))
    env = dataset.recover_environment() if args.kind == "torque" else None
    seeds = HELDOUT_LAYOUT_SEEDS_V2[: args.heldout]
    runs = []
    for seed in args.seeds:
        settings = CloningSettings(epochs=args.epochs, batch_size=args.batch_size, seed=seed)
        started = time.perf_counter()
        policy, losses = train_cloning(observations, actions, dataset.action_space, settings)
        trained = time.perf_counter() - started
        result = evaluate_cloned(policy, seeds, env=env)
        runs.append({"seed": seed, "train_s": round(trained, 2),
                     "eval_s": round(time.perf_counter() - started - trained, 2),
                     "final_loss": losses[-1], **result})  # fmt: skip
        low, high = result["success_wilson_95"]
        print(f"seed {seed}: reached the goal on {result['reached_goal']} / {result['layouts']} "
              f"held-out layouts [{100 * low:.1f}, {100 * high:.1f}] %, E / receding's "
              f"{result['energy_over_receding']:.3f}, train {trained:.1f} s, loss "
              f"{losses[-1]:.4g}")  # fmt: skip
    from ua_env.rollouts.robustness import wilson_interval

    reached = sum(r["reached_goal"] for r in runs)
    total = sum(r["layouts"] for r in runs)
    pooled = wilson_interval(reached, total)
    print(f"all seeds: {reached} / {total} [{100 * pooled[0]:.1f}, {100 * pooled[1]:.1f}] % "
          f"({dataset.total_episodes} episodes, {len(actions)} pairs)")  # fmt: skip
    if args.out is not None:
        from ua_env.io.atomic import atomic_write_text

        summary = {
            "command": "python -m optimizers.datasets.cloning "
            + " ".join(sys.argv[1:] if argv is None else argv),
            "dataset": DATASETS[args.kind], "episodes": dataset.total_episodes,
            "pairs": len(actions), "pooled_success_wilson_95": list(pooled), "runs": runs,
        }  # fmt: skip
        atomic_write_text(args.out, json.dumps(summary, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())

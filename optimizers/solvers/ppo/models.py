"""Building the SB3 model of a run (MaskablePPO or PPO), its logger, the thread limit and
the distribution checks."""

from __future__ import annotations

import contextlib
import sys

from optimizers.solvers.ppo.settings import ALGOS, PPOSettings


def algo_class(algo: str):
    if algo == "maskable":
        from sb3_contrib import MaskablePPO

        return MaskablePPO
    if algo == "ppo":
        from stable_baselines3 import PPO

        return PPO
    raise ValueError(f"algo must be one of {ALGOS}, got {algo!r}")


#: Adam over all of the policy's tensors at once instead of one by one: the same operations
#: in the same order, so the same run to the bit (tests/test_ppo.py), with less Python per
#: step (docs/rl.md, "Training throughput"). ``eps`` is Stable-Baselines3's own default for
#: Adam, which it sets only when given no optimizer_kwargs at all.
OPTIMIZER_KWARGS = {"foreach": True, "eps": 1e-5}


def build_model(algo: str, venv, settings: PPOSettings, seed: int, tensorboard_log, verbose):
    import torch
    from stable_baselines3.common.utils import LinearSchedule

    activation = {"tanh": torch.nn.Tanh, "relu": torch.nn.ReLU}[settings.activation]
    learning_rate = settings.learning_rate
    if settings.learning_rate_schedule == "linear":
        learning_rate = LinearSchedule(settings.learning_rate, 0.0, 1.0)
    return algo_class(algo)(
        "MlpPolicy",
        venv,
        learning_rate=learning_rate,
        n_steps=settings.n_steps,
        batch_size=settings.batch_size,
        n_epochs=settings.n_epochs,
        gamma=settings.gamma,
        gae_lambda=settings.gae_lambda,
        clip_range=settings.clip_range,
        ent_coef=settings.ent_coef,
        vf_coef=settings.vf_coef,
        max_grad_norm=settings.max_grad_norm,
        policy_kwargs={
            "net_arch": list(settings.net_arch),
            "activation_fn": activation,
            "optimizer_kwargs": dict(OPTIMIZER_KWARGS),
        },
        tensorboard_log=tensorboard_log,
        seed=seed,
        device="cpu",
        verbose=verbose,
    )


def stdout_logger(verbose: int):
    """SB3's logger printing to stdout (with ``verbose``) or nowhere, with no folder."""
    from stable_baselines3.common.logger import HumanOutputFormat, Logger

    return Logger(folder=None, output_formats=[HumanOutputFormat(sys.stdout)] if verbose else [])


def without_log_folder(model, verbose: int = 0):
    """``model`` (any SB3 algorithm) given :func:`stdout_logger`, returned.

    An SB3 model that has no logger of its own makes one at every ``learn()``, and with no
    ``tensorboard_log`` that logger's folder is a fresh, empty ``<tempdir>/SB3-<date>``
    (``stable_baselines3.common.logger.configure``), one per call, never removed. Every
    model ua-env trains without a TensorBoard folder goes through here."""
    model.set_logger(stdout_logger(verbose))
    return model


@contextlib.contextmanager
def limited_threads(threads: int | None, numba_threads: int | None = None):
    """Run torch on ``threads`` threads and numba on ``numba_threads`` (default: as many as
    torch) inside the block; None for both: leave them as they are.

    PyTorch and numba keep separate thread pools, each sized to every core by default; in
    one training process they take turns (the env step, then the network), and two pools
    of spinning threads on the same cores fight each other. A 64x64 MLP is too small to
    gain from threads, so torch gets one (``torch.set_num_threads(1)``, the default of
    ``ua-train-ppo``); numba may then use the cores for the compiled vector env
    (``--numba-threads``), under the thread policy of :mod:`ua_env.physics.threads`
    (one thread for a step that another program would hold up).
    Measured before that policy, on 2 busy cores, 10 240 steps of MaskablePPO ran at
    1 400 steps/s with 1 thread each, 690 with numba on 2 and 255 with both on 2
    (docs/performance.md).
    """
    if threads is None and numba_threads is None:
        yield
        return
    import numba
    import torch

    from ua_env.io.checks import check_threads

    for name, value in (("threads", threads), ("numba_threads", numba_threads)):
        if value is not None:
            check_threads(name, value)
    before = torch.get_num_threads(), numba.get_num_threads()
    if threads is not None:
        torch.set_num_threads(threads)
    numba_threads = threads if numba_threads is None else numba_threads
    numba.set_num_threads(min(numba_threads, numba.config.NUMBA_NUM_THREADS))
    try:
        yield
    finally:
        torch.set_num_threads(before[0])
        numba.set_num_threads(before[1])


@contextlib.contextmanager
def unchecked_distributions():
    """Inside the block, torch builds distributions without checking their arguments
    (``torch.distributions.Distribution.set_default_validate_args(False)``; restored after).

    MaskablePPO builds a new action distribution for every vector step of a rollout, every
    minibatch and every cloning step, and torch checks by default that the logits lie in
    their support, a test that costs as much as the rest of building the masked
    distribution, its log-probabilities and its entropy (docs/rl.md, "Training
    throughput"). The checks change no number, so a run is the same to the bit without
    them; a NaN in the network's output still stops a rollout (sampling refuses it).
    """
    from torch.distributions import Distribution

    before = Distribution._validate_args
    Distribution.set_default_validate_args(False)
    try:
        yield
    finally:
        Distribution.set_default_validate_args(before)

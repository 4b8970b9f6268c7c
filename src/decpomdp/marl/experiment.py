"""Train IPPO, MAPPO or QMIX with BenchMARL on a Dec-POMDP; extract the decentralized policy.

:func:`train_marl` builds BenchMARL's ``Experiment`` on :class:`~decpomdp.marl.task.
DecPOMDPTask` with the library's own configuration files (``ExperimentConfig``, the
algorithm's config, ``GruConfig``), changes what :data:`ADAPTER_SETTINGS` lists and what the
protocol fixes (the frames, the discount, the seed, CPU, no evaluation or loggers of its
own), runs it for ``frames`` environment steps (BenchMARL's frames: one step of one copy of
the model, every agent acting, the same count as a learner's step), and returns the
trained actor as a :class:`~decpomdp.marl.policy.MarlPolicy`.

Centralized training, decentralized execution: MAPPO's critic and QMIX's mixer read the
model's state during training; IPPO's critic reads each agent's own input. The returned
policy reads each agent's own history only.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import tempfile
import time
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any

import torch

from decpomdp.budget import BudgetExceeded, parse_memory
from decpomdp.errors import ConfigError
from decpomdp.marl.env import features_of
from decpomdp.marl.policy import ACTIVATIONS, GruLayer, MarlPolicy
from decpomdp.marl.task import DecPOMDPTask

__all__ = ["train_marl", "MarlResult", "ALGORITHMS", "ADAPTER_SETTINGS", "library_versions",
           "frame_bytes", "buffer_frames"]

#: The algorithms and their BenchMARL config classes (by name, imported on use).
ALGORITHMS = {"ippo": "IppoConfig", "mappo": "MappoConfig", "qmix": "QmixConfig"}

#: Where the adapter departs from BenchMARL's configuration files (tuned for VMAS, millions of
#: frames), for models of a few states and observations on a CPU: a smaller GRU, fewer
#: optimizer passes per batch, and the PPO paper's order of learning rate. Each is a default:
#: the ``experiment``, ``algorithm`` and ``model`` settings of a run override it.
ADAPTER_SETTINGS: dict[str, dict[str, Any]] = {
    "experiment": {"lr": 5e-4, "on_policy_n_minibatch_iters": 10,
                   "on_policy_minibatch_size": 1500, "off_policy_n_optimizer_steps": 100},
    "algorithm": {},
    "model": {"hidden_size": 64, "mlp_num_cells": [64]},
}
#: What the protocol fixes (not settable): one device, no evaluation, logging or
#: checkpoints of BenchMARL's own, and parameter sharing.
_FIXED = {"sampling_device": "cpu", "train_device": "cpu", "buffer_device": "cpu",
          "evaluation": False, "render": False, "loggers": [], "create_json": False,
          "checkpoint_interval": 0, "checkpoint_at_end": False, "share_policy_params": True,
          "collect_with_grad": False, "parallel_collection": False}


def frame_bytes(flat, features) -> int:
    """An upper estimate of the bytes one frame takes in BenchMARL's off-policy replay buffer
    (QMIX's): float32 for the state (``|S| + 1``) and every agent's input, now and next, its
    action values, chosen value, rewards; int64 for the actions and two indices; eight
    flags; a quarter on top for what a later version may add (a test holds it between what
    the storage allocates and twice that)."""
    n, A = int(flat.n_agents), int(features.n_actions)
    floats = 2 * (int(flat.n_states) + 1) + 2 * n * int(features.dim) + n * A + 4 * n + 1
    return int(1.25 * (4 * floats + 8 * (n + 2) + 8))


def buffer_frames(frames: int, per_frame: int, limit: int, horizon: int, batch: int,
                  size: int) -> int:
    """The replay buffer's capacity in frames: BenchMARL's ``size``, or what ``limit`` bytes
    hold (whole episodes) when the run would fill more than that; BudgetExceeded when not
    even one collected batch fits."""
    fits = int(limit) // int(per_frame)
    fits -= fits % horizon
    if fits < batch:
        raise BudgetExceeded("memory", f"one collected batch of {batch:,} frames needs "
                             f"{batch * per_frame / 2**20:,.0f} MiB in the replay buffer "
                             f"({per_frame:,} bytes a frame); memory_limit is "
                             f"{limit / 2**20:,.0f} MiB")
    return fits if min(int(frames), int(size)) > fits else int(size)


def library_versions() -> dict[str, str | None]:
    """Installed versions of BenchMARL and what it runs on."""
    out: dict[str, str | None] = {}
    for name in ("benchmarl", "torchrl", "tensordict", "torch"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


@dataclass
class MarlResult:
    """A trained MARL policy and how it was trained.

    Attributes
    ----------
    policy : the decentralized policy (:class:`~decpomdp.marl.policy.MarlPolicy`).
    algorithm : ``ippo``, ``mappo`` or ``qmix``.
    frames : environment steps trained (BenchMARL's frames; at least the budget asked for,
        rounded up to whole collection batches).
    seed : BenchMARL's seed.
    seconds : training time.
    settings : the BenchMARL configuration as run (experiment, algorithm, model).
    library : name and versions (:func:`library_versions`).
    training_return : BenchMARL's mean undiscounted episode return of the last batch.
    actor : BenchMARL's trained policy module (torch), which ``policy`` reproduces; not
        part of any record.
    buffer_bytes_per_frame : what an off-policy replay buffer's storage allocated per frame
        (None on-policy).
    """

    policy: MarlPolicy
    algorithm: str
    frames: int
    seed: int
    seconds: float
    settings: dict[str, dict[str, Any]]
    library: dict[str, Any] = field(default_factory=dict)
    training_return: float | None = None
    actor: Any = field(default=None, repr=False)
    buffer_bytes_per_frame: int | None = None


def _jsonable(value: Any) -> Any:
    if isinstance(value, (bool, int, float, str, type(None))):
        return value
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, type):
        return f"{value.__module__}.{value.__qualname__}"
    return repr(value)


def _apply(config: Any, given: dict[str, Any], what: str) -> None:
    names = {f.name for f in dataclasses.fields(config)}
    for key, value in given.items():
        if key not in names:
            raise ConfigError(f"{what}: {key!r} is not a field of BenchMARL's "
                              f"{type(config).__name__} (fields: {', '.join(sorted(names))})")
        setattr(config, key, value)


def _configs(algorithm: str, settings: dict[str, dict[str, Any]] | None):
    import benchmarl.algorithms as algorithms
    from benchmarl.experiment import ExperimentConfig
    from benchmarl.models import GruConfig

    if algorithm not in ALGORITHMS:
        raise ConfigError(f"algorithm must be one of {', '.join(ALGORITHMS)}, got {algorithm!r}")
    settings = settings or {}
    unknown = set(settings) - set(ADAPTER_SETTINGS)
    if unknown:
        raise ConfigError(f"settings: unknown table(s) {sorted(unknown)} (known: experiment, "
                          "algorithm, model)")
    experiment = ExperimentConfig.get_from_yaml()
    algo = getattr(algorithms, ALGORITHMS[algorithm]).get_from_yaml()
    model = GruConfig.get_from_yaml()
    for config, part in ((experiment, "experiment"), (algo, "algorithm"), (model, "model")):
        _apply(config, {**ADAPTER_SETTINGS[part], **settings.get(part, {})}, part)
    fixed = set(_FIXED) & set(settings.get("experiment", {}))
    if fixed:
        raise ConfigError(f"settings.experiment: {sorted(fixed)} are fixed by the adapter")
    _apply(experiment, _FIXED, "experiment")
    return experiment, algo, model


def train_marl(model, algorithm: str = "mappo", *, frames: int, horizon: int = 50,
               discount: float = 0.95, seed: int = 0,
               settings: dict[str, dict[str, Any]] | None = None, greedy: bool = False,
               progress: bool = False, folder: str | Path | None = None,
               memory_limit: int | str = "8G") -> MarlResult:
    """Train ``algorithm`` on ``model`` for ``frames`` environment steps; return the policy.

    Parameters
    ----------
    model : a flat :class:`~decpomdp.DecPOMDP` (or anything with ``.flatten()``).
    algorithm : ``ippo``, ``mappo`` or ``qmix``.
    frames : environment steps to train (one step of one copy of the model).
    horizon : the episode length (the criterion's ``H``); each collection batch is cut into
        whole episodes (BenchMARL's number of copies per batch is ``batch // horizon``).
    discount : BenchMARL's ``gamma``.
    seed : BenchMARL's seed (torch, NumPy and the environment's Generator).
    settings : ``{"experiment": {...}, "algorithm": {...}, "model": {...}}``: fields of
        BenchMARL's ``ExperimentConfig``, the algorithm's config and ``GruConfig``, over
        :data:`ADAPTER_SETTINGS`.
    greedy : the extracted PPO policy takes its argmax (BenchMARL's deterministic
        evaluation) instead of sampling its softmax, as the library's learners are tested;
        QMIX's is always greedy.
    progress : BenchMARL's progress bar (mean training return per batch).
    folder : where BenchMARL writes its experiment folder (default: a temporary one).
    memory_limit : the most an off-policy replay buffer may hold: where ``frames`` frames
        would need more (:func:`frame_bytes` each, estimated before anything is allocated),
        the buffer keeps the latest frames that fit (``off_policy_memory_size`` in the
        record's settings says how many); BudgetExceeded if one collected batch does not.
    """
    from benchmarl.experiment import Experiment
    from benchmarl.models.gru import Gru

    flat = model.flatten()
    if isinstance(frames, bool) or int(frames) != frames or frames < 1:
        raise ConfigError(f"frames must be a positive integer, got {frames!r}")
    experiment, algo, gru = _configs(algorithm, settings)
    features = features_of(flat, horizon)
    experiment.max_n_frames = int(frames)
    experiment.gamma = float(discount)
    on_policy = algo.on_policy()
    prefix = "on_policy" if on_policy else "off_policy"
    batch = min(getattr(experiment, f"{prefix}_collected_frames_per_batch"), int(frames))
    batch = max(horizon, batch - batch % horizon)  # whole episodes per copy
    setattr(experiment, f"{prefix}_collected_frames_per_batch", batch)
    setattr(experiment, f"{prefix}_n_envs_per_worker", batch // horizon)
    if on_policy:
        experiment.on_policy_minibatch_size = min(experiment.on_policy_minibatch_size, batch)
    else:
        per_frame = frame_bytes(flat, features)
        experiment.off_policy_memory_size = buffer_frames(
            int(frames), per_frame, parse_memory(memory_limit), horizon, batch,
            experiment.off_policy_memory_size)
    task = DecPOMDPTask(flat, horizon)
    torch.set_num_threads(1)
    with contextlib.ExitStack() as stack:
        if folder is None:
            folder = stack.enter_context(tempfile.TemporaryDirectory(prefix="benchmarl-"))
        experiment.save_folder = str(folder)
        stack.enter_context(_progress_bar(progress))
        start = time.perf_counter()
        run = Experiment(task=task, algorithm_config=algo, model_config=gru, seed=int(seed),
                         config=experiment)
        run.run()
        seconds = time.perf_counter() - start
        actor = next(m for m in run.policy.modules() if isinstance(m, Gru))
        policy = _extract(actor, features, "categorical" if on_policy else "greedy", greedy)
        frames_done = int(run.total_frames)
        stored = None
        if not on_policy:  # what the buffer's storage allocated per frame (tests: <= estimate)
            storage = next(iter(run.replay_buffers.values())).storage
            if len(storage):
                data = storage._storage
                stored = int(data.bytes() // max(1, data.batch_size.numel()))
        mean_return = float(run.mean_return)
    record = {"experiment": _jsonable(dataclasses.asdict(experiment)),
              "algorithm": _jsonable(dataclasses.asdict(algo)),
              "model": _jsonable(dataclasses.asdict(gru))}
    record["experiment"].pop("save_folder", None)
    return MarlResult(policy, algorithm, frames_done, int(seed), seconds, record,
                      {"name": "BenchMARL", "versions": library_versions()}, mean_return,
                      run.policy, stored)


@contextlib.contextmanager
def _progress_bar(show: bool):
    """BenchMARL's tqdm bar, or none (it always draws one)."""
    import benchmarl.experiment.experiment as module

    original = module.tqdm
    if not show:
        module.tqdm = functools.partial(original, disable=True)
    try:
        yield
    finally:
        module.tqdm = original


def _extract(actor, features, head: str, greedy: bool) -> MarlPolicy:
    """The weights of BenchMARL's shared ``Gru`` actor as a :class:`MarlPolicy`."""
    params = actor.gru.params.detach()
    layers = []
    for i in range(actor.n_layers):
        w = {k: params["grus", str(i), k].double().numpy().copy()
             for k in ("weight_ih", "weight_hh", "bias_ih", "bias_hh")}
        if w["weight_ih"].ndim != 2:
            raise ConfigError("the extracted policy needs one shared actor "
                              "(share_policy_params = true)")
        layers.append(GruLayer(w["weight_ih"], w["weight_hh"], w["bias_ih"], w["bias_hh"]))
    mlp_params = actor.mlp.params.detach()
    steps: list[tuple] = []
    for name, module in actor.mlp._empty_net.named_children():
        if isinstance(module, torch.nn.Linear):
            steps.append(("linear", mlp_params[name, "weight"].double().numpy().copy(),
                          mlp_params[name, "bias"].double().numpy().copy()))
        else:
            kind = type(module).__name__
            if kind not in ACTIVATIONS:
                raise ConfigError(f"the extracted policy runs {', '.join(ACTIVATIONS)} "
                                  f"activations, not {kind}")
            steps.append((kind,))
    return MarlPolicy(features, layers, steps, head, greedy=greedy)

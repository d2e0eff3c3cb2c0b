"""The optimiser of both networks and the copies of its state that training keeps.

Both are built for speed with the numbers unchanged: training with the same config and data
gives the same weights, bit for bit, as with torch's defaults.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import TYPE_CHECKING, TypeVar

if TYPE_CHECKING:
    import torch
    from torch.optim.swa_utils import AveragedModel

State = TypeVar("State")


def adam(parameters: Iterable, rate: float):
    """Adam with torch's foreach kernels: on the CPU they run the per-tensor kernels of its
    default implementation one tensor after another (the same numbers), from one Python call for
    every parameter instead of one each."""
    import torch

    return torch.optim.Adam(parameters, lr=rate, foreach=True)


def clip_gradients(parameters: Iterable, max_norm: float) -> None:
    """Scale the gradients to a total norm of at most max_norm, with foreach kernels as in adam."""
    import torch

    torch.nn.utils.clip_grad_norm_(parameters, max_norm, foreach=True)


def moving_average(net: torch.nn.Module, decay: float) -> AveragedModel:
    """The exponential moving average of `net`'s weights (torch's AveragedModel, foreach lerp),
    to be updated after each step; its `module` is a network like `net`."""
    from torch.optim.swa_utils import AveragedModel, get_ema_multi_avg_fn

    return AveragedModel(net, multi_avg_fn=get_ema_multi_avg_fn(decay))


def snapshot(state: State) -> State:
    """A copy of a state dict (a module's or an optimiser's) with every tensor cloned: what
    copy.deepcopy gives at a fifth of its cost, which each epoch before the attractor phase pays
    twice (the best weights are the last ones there)."""
    import torch

    if isinstance(state, torch.Tensor):
        return state.detach().clone()  # type: ignore[return-value]
    if isinstance(state, dict):
        return {key: snapshot(value) for key, value in state.items()}  # type: ignore[return-value]
    if isinstance(state, list):
        return [snapshot(value) for value in state]  # type: ignore[return-value]
    return state

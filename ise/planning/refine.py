"""Refinement (design §2 step 5, optional): optimise the state embedding against an observed failure.

With the shared video model frozen in *identification* mode, Adam (lr 1e-3 in the paper) updates only
the embedding e to lower the diffusion loss of the observed failed interaction(s) x:

    e ← e − Adam(∇_e  E_{t, ε} [ w(t) · ‖v_θ(x_t, x_0^first, t, task, e, identify) − v_target‖² ])

``init`` e comes from retrieval or from N(μ, Σ) of the canonical embeddings (``gaussian_init``).
"""

from __future__ import annotations

import numpy as np
import torch

from ise.models import MODE_IDENTIFY


def gaussian_init(states: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """n draws from N(μ, Σ) fitted to the canonical state vectors ``states`` (rows)."""
    mu = states.mean(axis=0)
    cov = np.cov(states, rowvar=False) if len(states) > 1 else np.eye(states.shape[1])
    return rng.multivariate_normal(mu, cov, size=n, method="eigh").astype(np.float32)


def refine_embeddings(module, videos: torch.Tensor, task: int, init: np.ndarray, steps: int, lr: float,
                      batch: int, generator: torch.Generator,
                      net: torch.nn.Module | None = None) -> tuple[np.ndarray, list[float]]:
    """Refine each row of ``init`` (n, D) independently on the failed interactions ``videos``.

    Args:
        module: the video model (:class:`ise.models.sampling.TrainedVideoModel`, or the Lightning module
            that trained it): its EMA network is used, frozen.
        videos: float (k, 8, 3, r, r) in [−1, 1]: the observed failed interactions at the model's size.
        task: task index.
        init: (n, D) initial embeddings.
        steps, lr: Adam steps and learning rate; batch: (t, ε) draws per failure and step.
        generator: for the timesteps and noise.
        net: the network to run (default: the module's EMA network), e.g. the planner's bf16-weight
            copy of it (:attr:`ise.planning.planner.Planner.net`, the same results under autocast).

    Returns:
        The refined embeddings (n, D) and the mean loss per step (for logging).
    """
    net = module.ema if net is None else net
    net.requires_grad_(False)
    n, k = init.shape[0], videos.shape[0]
    e = torch.tensor(init, dtype=torch.float32, requires_grad=True)
    opt = torch.optim.Adam([e], lr=lr)
    # every (embedding, failure, draw) triple is one row of the batch
    x = videos.repeat_interleave(batch, 0).repeat(n, 1, 1, 1, 1)
    first, x0 = x[:, 0], x[:, 1:]
    rows = torch.arange(n).repeat_interleave(k * batch)
    task_t = torch.full((len(x),), task, dtype=torch.long)
    mode = torch.full((len(x),), MODE_IDENTIFY, dtype=torch.long)
    ones = torch.ones(len(x), dtype=torch.bool)
    losses = []
    for _ in range(steps):
        t = torch.randint(0, module.diffusion.num_timesteps, (len(x),), generator=generator)
        noise = torch.randn(x0.shape, generator=generator)

        def model_fn(xt, tt):
            return net(xt, first, tt, task_t, e[rows], ones, mode)

        # sum over embeddings of each one's mean loss: the embeddings' gradients stay independent
        loss = module.diffusion.loss(model_fn, x0, t, noise).view(n, -1).mean(1).sum()
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item() / n)
    return e.detach().numpy(), losses

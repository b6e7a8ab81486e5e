"""DAC's optimizer step and gradient clipping: torch's arithmetic without its per-parameter Python.
DAC's policy has many small parameter tensors (61 for 4 options), so `Adam.step()` and
`clip_grad_norm_` spent most of their time on Python around them (building and checking lists,
reading each step count one by one), not on arithmetic."""

from __future__ import annotations

from collections.abc import Sequence

import torch as th


def adam_step(optimizer: th.optim.Optimizer) -> None:
    """`optimizer.step()`, the same bits, for a plain Adam whose parameters with a gradient have all
    stepped before: on each, the arithmetic of torch's per-tensor step (what `step()` runs on CPU), as
    torch's multi-tensor step writes it (checked equal in bindings/tests/test_dac_speed.py). Anything
    else (another optimizer, one group's option set, a parameter's first step that makes its state)
    is `optimizer.step()` itself."""
    groups = optimizer.param_groups
    g = groups[0]
    plain = (
        isinstance(optimizer, th.optim.Adam)
        and len(groups) == 1
        and isinstance(g["lr"], float)
        and g["weight_decay"] == 0
        and not any(g.get(k) for k in ("amsgrad", "maximize", "capturable", "differentiable", "fused"))
    )
    params = [p for p in g["params"] if p.grad is not None] if plain else []
    states = [optimizer.state.get(p) for p in params]
    if not params or not all(states):
        optimizer.step()
        return
    grads = [p.grad for p in params]
    steps = [s["step"] for s in states]  # type: ignore[index]  # (all not None: checked above)
    exp_avgs = [s["exp_avg"] for s in states]  # type: ignore[index]
    exp_avg_sqs = [s["exp_avg_sq"] for s in states]  # type: ignore[index]
    lr, (beta1, beta2), eps = g["lr"], g["betas"], g["eps"]
    with th.no_grad():
        th._foreach_add_(steps, 1.0)
        th._foreach_lerp_(exp_avgs, grads, 1 - beta1)
        th._foreach_mul_(exp_avg_sqs, beta2)
        th._foreach_addcmul_(exp_avg_sqs, grads, grads, 1 - beta2)
        counts = th.stack(steps).tolist()  # one read of every step count (integers, exact as floats)
        step_size = [(lr / (1 - beta1**c)) * -1 for c in counts]
        denom = th._foreach_sqrt(exp_avg_sqs)
        th._foreach_div_(denom, [(1 - beta2**c) ** 0.5 for c in counts])
        th._foreach_add_(denom, eps)
        th._foreach_addcdiv_(params, exp_avgs, denom, step_size)


def clip_grad_norm(params: Sequence[th.Tensor], max_norm: float) -> None:
    """`torch.nn.utils.clip_grad_norm_(params, max_norm)` on CPU tensors of one dtype, the same bits:
    the gradients scaled by min(1, max_norm / (their total 2-norm + 1e-6)), computed as torch does."""
    grads = [p.grad for p in params if p.grad is not None]
    if not grads:
        return
    with th.no_grad():
        total = th.linalg.vector_norm(th.stack(th._foreach_norm(grads, 2.0)), 2.0)
        th._foreach_mul_(grads, th.clamp(float(max_norm) / (total + 1e-6), max=1.0))

"""Levenberg–Marquardt training of a small torch network on a sum-of-squares loss (thesis §2.3.2: the
nets were trained with MATLAB's `trainlm`).  Hand-written on torch's Jacobian tools because torch ships
no LM optimiser: the residual Jacobian J (n × P, over the flattened parameters) comes from
`torch.func.vmap(torch.func.jacrev(...))`, and each step solves (JᵀJ + μI) δ = Jᵀe with e = y − ŷ.
μ adapts as in trainlm: ×`mu_dec` (0.1) after a step that lowers the loss, ×`mu_inc` (10) and retry
after one that does not, stop above `mu_max`.  Early stopping as trainlm's validation check: stop after
`max_fail` (6) consecutive epochs without a new best loss on the held-back set and return the best
parameters.  Deterministic: no randomness inside (seed the initial weights).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import torch
from torch.func import functional_call, jacrev, vmap


@dataclass
class LMResult:
    epochs: int
    stop_reason: str
    train_mse: list[float] = field(default_factory=list)
    val_mse: list[float] = field(default_factory=list)
    best_epoch: int = 0
    mu: float = 0.0


def flat_parameters(model: torch.nn.Module) -> torch.Tensor:
    return torch.cat([p.detach().reshape(-1) for p in model.parameters()])


def set_flat_parameters(model: torch.nn.Module, theta: torch.Tensor) -> None:
    with torch.no_grad():
        i = 0
        for p in model.parameters():
            p.copy_(theta[i : i + p.numel()].view_as(p))
            i += p.numel()


def levenberg_marquardt(
    model: torch.nn.Module,
    X: torch.Tensor,
    y: torch.Tensor,
    *,
    X_val: torch.Tensor | None = None,
    y_val: torch.Tensor | None = None,
    mu: float = 1e-3,
    mu_dec: float = 0.1,
    mu_inc: float = 10.0,
    mu_max: float = 1e10,
    epochs: int = 200,
    max_fail: int = 6,
    min_grad: float = 1e-7,
    goal: float = 0.0,
) -> LMResult:
    """Fit `model` (output (n, 1) or (n,)) to targets y in place; returns the training history."""
    names = [n for n, _ in model.named_parameters()]
    shapes = [p.shape for _, p in model.named_parameters()]
    sizes = [p.numel() for _, p in model.named_parameters()]
    y = y.reshape(-1)

    def unflatten(theta):
        return {n: t.view(s) for n, t, s in zip(names, torch.split(theta, sizes), shapes)}

    def predict(theta, inputs):
        return functional_call(model, unflatten(theta), (inputs,)).reshape(-1)

    def predict_one(theta, x):
        return functional_call(model, unflatten(theta), (x.unsqueeze(0),)).reshape(())

    jacobian = vmap(jacrev(predict_one), in_dims=(None, 0))

    def mse(theta, inputs, targets):
        r = targets - predict(theta, inputs)
        return float(torch.dot(r, r)) / len(targets)

    theta = flat_parameters(model).clone()
    eye = torch.eye(len(theta), dtype=theta.dtype)
    use_val = X_val is not None and y_val is not None and len(y_val) > 0
    if use_val and y_val is not None:
        y_val = y_val.reshape(-1)
    res = LMResult(epochs=0, stop_reason="epochs")
    with torch.no_grad():
        loss = mse(theta, X, y)
        best_theta, best_val = theta.clone(), mse(theta, X_val, y_val) if use_val else loss
        fails = 0
        res.train_mse.append(loss)
        if use_val:
            res.val_mse.append(best_val)
        for epoch in range(1, epochs + 1):
            e = y - predict(theta, X)
            J = jacobian(theta, X)  # (n, P) = ∂ŷ/∂θ
            g = J.T @ e
            if float(g.norm()) < min_grad:
                res.stop_reason = "min_grad"
                break
            H = J.T @ J
            while True:
                delta = torch.linalg.solve(H + mu * eye, g)
                cand = theta + delta
                cand_loss = mse(cand, X, y)
                if cand_loss < loss:
                    theta, loss, mu = cand, cand_loss, mu * mu_dec
                    break
                mu *= mu_inc
                if mu > mu_max:
                    break
            res.epochs = epoch
            if mu > mu_max:
                res.stop_reason = "mu_max"
                break
            res.train_mse.append(loss)
            if use_val:
                v = mse(theta, X_val, y_val)
                res.val_mse.append(v)
                if v < best_val:
                    best_theta, best_val, fails, res.best_epoch = theta.clone(), v, 0, epoch
                else:
                    fails += 1
                    if fails >= max_fail:
                        res.stop_reason = "max_fail"
                        break
            else:
                best_theta, res.best_epoch = theta.clone(), epoch
            if loss <= goal:
                res.stop_reason = "goal"
                break
    res.mu = mu
    set_flat_parameters(model, best_theta)
    return res

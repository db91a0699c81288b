"""Network specs (the run format's NET objects) and flat parameter vectors from PyTorch.

A spec describes an MLP: ``layers`` [in, h1, ..., out], the hidden activation, the output head
(``linear``, ``tanh``: output_scale·tanh, ``squashed-gaussian``: SB3's squashed Gaussian whose
2m outputs are the mean then the log-std, ``gaussian``: PPO's and A2C's Gaussian whose m outputs
are the mean, with a state-independent log-std of m parameters of its own, ``categorical``: k
logits, ``greedy``: DQN's k action values), and whether its layers have biases. A flat parameter
vector lists per layer the weight [out, in] row-major, then the bias [out] — PyTorch
``nn.Linear`` order; a squashed-Gaussian actor's last layer is its mean head and its log-std head
stacked (mean rows first); a Gaussian actor's vector ends with its m log-stds. torch is imported
only when a module or tensor is given.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Sequence

import numpy as np

ACTIVATIONS = ("relu", "tanh", "bipolar")
HEADS = ("linear", "tanh", "squashed-gaussian", "gaussian", "categorical", "greedy")


def mlp_spec(
    layers: Sequence[int],
    activation: str = "relu",
    head: str = "linear",
    output_scale: float = 1.0,
    bias: bool = True,
    log_std_min: float = -20.0,
    log_std_max: float = 2.0,
    squash: bool = False,
) -> dict:
    """The spec of an MLP with ``layers`` [in, h1, ..., out] (``out`` = 2m for a squashed-Gaussian
    actor of m actions, m for a Gaussian one, k for a categorical or greedy one of k actions),
    ``activation`` after every hidden layer (``relu``, ``tanh``), and the output ``head``. SB3's
    log-std clamp [−20, 2] is the default; ``squash``: a Gaussian's action is tanh(μ + σε)."""
    layers = [int(x) for x in layers]
    if len(layers) < 2 or min(layers) < 1:
        raise ValueError(f"layers = {layers}: give at least an input and an output width, each ≥ 1")
    if activation not in ACTIVATIONS:
        raise ValueError(f"activation = {activation!r}: use one of {', '.join(ACTIVATIONS)}")
    if head not in HEADS:
        raise ValueError(f"head = {head!r}: use one of {', '.join(HEADS)}")
    spec = {
        "layers": layers,
        "hidden_activation": activation,
        "output_activation": "tanh" if head == "tanh" else "identity",
        "output_scale": float(output_scale),
        "bias": bool(bias),
        "head": {"kind": head},
    }
    if head == "squashed-gaussian":
        spec["head"].update(log_std_min=float(log_std_min), log_std_max=float(log_std_max))
    if head == "gaussian" and squash:
        spec["head"]["squash"] = True
    return spec


def _torch():
    import torch

    return torch


def spec_from_module(module: Any, head: str | None = None, output_scale: float = 1.0) -> dict:
    """The spec of a PyTorch MLP (an ``nn.Sequential`` of ``nn.Linear`` layers with ReLU or Tanh
    between them, or any module whose submodules are those in order). A final ``nn.Tanh`` makes
    the head ``tanh`` unless ``head`` says otherwise."""
    nn = _torch().nn
    linears, acts = [], []
    for m in module.modules():
        if isinstance(m, nn.Linear):
            linears.append(m)
        elif isinstance(m, (nn.ReLU, nn.Tanh)):
            acts.append((len(linears), "relu" if isinstance(m, nn.ReLU) else "tanh"))
        elif len(list(m.children())) == 0 and any(True for _ in m.parameters(recurse=False)):
            raise ValueError(
                f"module {type(m).__name__} has parameters but is not nn.Linear; "
                "rlscape describes MLPs of Linear layers"
            )
    if not linears:
        raise ValueError(f"{type(module).__name__} holds no nn.Linear layer")
    hidden = {a for i, a in acts if i < len(linears)}
    if len(hidden) > 1:
        raise ValueError(f"{type(module).__name__} mixes activations {sorted(hidden)}; give one")
    final_tanh = any(i == len(linears) and a == "tanh" for i, a in acts)
    layers = [linears[0].in_features] + [lin.out_features for lin in linears]
    biases = {lin.bias is not None for lin in linears}
    if len(biases) > 1:
        raise ValueError(f"{type(module).__name__}: some Linear layers have biases and some not")
    return mlp_spec(
        layers,
        activation=hidden.pop() if hidden else "relu",
        head=head or ("tanh" if final_tanh else "linear"),
        output_scale=output_scale,
        bias=biases.pop(),
    )


def _to_numpy(x: Any, name: str) -> np.ndarray:
    if hasattr(x, "detach"):  # a torch tensor
        x = x.detach().cpu()
        if x.dtype not in (_torch().float32, _torch().float64):
            raise ValueError(f"`{name}` is a tensor of dtype {x.dtype}; pass float32 or float64")
        return x.numpy()
    a = np.asarray(x)
    if a.dtype not in (np.float32, np.float64):
        raise ValueError(f"`{name}` is an array of dtype {a.dtype}; pass float32 or float64")
    return a


def flatten(value: Any, spec: dict, name: str) -> np.ndarray:
    """The flat parameter vector of ``value`` for a network of ``spec``: an ``nn.Module`` (its
    parameters), a state dict (its ``*.weight`` / ``*.bias`` entries in order), or a flat array as
    it is. A state dict that is not an MLP of the spec raises ``ValueError`` naming the key.

    A Gaussian actor (head ``gaussian``) is its MLP and then its m log-stds: a pair ``(mlp,
    log_std)`` (SB3's ``log_std``, CleanRL's ``actor_logstd``), or a module or state dict whose
    last entry, after the Linear layers, is the log-std (any name but ``*weight``/``*bias``)."""
    gaussian = spec["head"]["kind"] == "gaussian"
    m = spec["layers"][-1]
    if gaussian and isinstance(value, (tuple, list)):
        if len(value) != 2:
            raise ValueError(f"`{name}`: a Gaussian actor is a pair (mlp, log_std); got {len(value)} items")
        mlp = flatten(value[0], {**spec, "head": {"kind": "linear"}}, name)
        log_std = _to_numpy(value[1], f"{name} log_std").reshape(-1)
        if log_std.size != m:
            raise ValueError(f"`{name}`: the log-std has {log_std.size} values; the actor has {m} actions")
        dtype = np.result_type(mlp, log_std)
        return np.concatenate([mlp.astype(dtype, copy=False), log_std.astype(dtype, copy=False)])
    if hasattr(value, "named_parameters") and callable(value.named_parameters):
        items = list(value.named_parameters())
    elif isinstance(value, Mapping):
        items = list(value.items())
    else:
        a = _to_numpy(value, name)
        if a.ndim != 1:
            raise ValueError(
                f"`{name}` has shape {a.shape}; pass a flat parameter vector, a state dict or a module"
            )
        return a
    if gaussian:
        if not items or items[-1][0].endswith("weight") or items[-1][0].endswith("bias"):
            raise ValueError(
                f"`{name}`: a Gaussian actor needs its log-std after its Linear layers; pass "
                "(mlp, log_std), or a module or state dict ending with it"
            )
        return flatten((dict(items[:-1]), items[-1][1]), spec, name)
    layers, bias = spec["layers"], spec["bias"]
    squashed = spec["head"]["kind"] == "squashed-gaussian"
    for k, _ in items:
        if not (k.endswith("weight") or k.endswith("bias")):
            raise ValueError(
                f"`{name}`: state dict key {k!r} is not a Linear layer's weight or bias; "
                f"rlscape takes an MLP of the spec {layers}"
            )
    arrays = [(k, _to_numpy(v, f"{name}[{k!r}]")) for k, v in items]
    parts: list[np.ndarray] = []
    i, nl = 0, len(layers) - 1
    for l in range(nl):
        n_in, n_out = layers[l], layers[l + 1]
        last = l == nl - 1
        # a squashed-Gaussian actor's last layer may come as its two heads (mean, then log-std)
        heads = 2 if (last and squashed and i < len(arrays) and arrays[i][1].shape == (n_out // 2, n_in)) else 1
        rows = n_out // heads
        ws, bs = [], []
        for _ in range(heads):
            if i >= len(arrays):
                raise ValueError(
                    f"`{name}`: the state dict ends before layer {l} of the spec {layers}"
                )
            k, w = arrays[i]
            if not k.endswith("weight") or w.shape != (rows, n_in):
                raise ValueError(
                    f"`{name}`: state dict key {k!r} has shape {tuple(w.shape)}; layer {l} of "
                    f"the spec {layers} needs a weight of shape ({rows}, {n_in})"
                )
            i += 1
            ws.append(w.reshape(-1))
            if i < len(arrays) and arrays[i][0].endswith("bias"):
                k, b = arrays[i]
                if not bias:
                    raise ValueError(
                        f"`{name}`: state dict key {k!r} is a bias, but the spec has bias = False"
                    )
                if b.shape != (rows,):
                    raise ValueError(
                        f"`{name}`: state dict key {k!r} has shape {tuple(b.shape)}; layer {l} "
                        f"needs a bias of shape ({rows},)"
                    )
                bs.append(b)
                i += 1
            elif bias:
                raise ValueError(
                    f"`{name}`: state dict key {k!r} has no bias after it, but the spec has bias = True"
                )
            else:
                bs.append(np.zeros(rows, dtype=w.dtype))
        parts.extend(ws)
        parts.extend(bs)
    if i != len(arrays):
        raise ValueError(
            f"`{name}`: state dict key {arrays[i][0]!r} is beyond the spec {layers}"
        )
    dtype = np.result_type(*parts)
    return np.concatenate([p.astype(dtype, copy=False) for p in parts])

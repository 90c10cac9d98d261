"""Loads an etna-train weights file with the Python safetensors reader and
runs the network with PyTorch's LSTM equations in numpy (no torch needed):

    i = σ(W_ii x + b_ii + W_hi h + b_hi)   f = σ(W_if x + b_if + W_hf h + b_hf)
    g = tanh(W_ig x + b_ig + W_hg h + b_hg) o = σ(W_io x + b_io + W_ho h + b_ho)
    c' = f c + i g                          h' = o tanh(c')

with weight_ih_l0 = [W_ii; W_if; W_ig; W_io] (PyTorch's row blocks), then
dense1 (ReLU), dense2, de-standardisation. Compares with candle's outputs.

usage: pytorch_lstm_check.py WEIGHTS.safetensors IO.json
"""
import json
import sys

import numpy as np
from safetensors import safe_open
from safetensors.numpy import load_file

EXPECTED = {
    "lstm.weight_ih_l0": (100, 59),
    "lstm.weight_hh_l0": (100, 25),
    "lstm.bias_ih_l0": (100,),
    "lstm.bias_hh_l0": (100,),
    "dense1.weight": (64, 25),
    "dense1.bias": (64,),
    "dense2.weight": (30, 64),
    "dense2.bias": (30,),
    "standardization.feature_mean": (59,),
    "standardization.feature_std": (59,),
    "standardization.target_mean": (30,),
    "standardization.target_std": (30,),
}


def sigmoid(x):
    return 1.0 / (1.0 + np.exp(-x))


def main(weights_path, io_path):
    t = load_file(weights_path)
    assert set(t) == set(EXPECTED), sorted(t)
    for name, shape in EXPECTED.items():
        assert t[name].shape == shape, (name, t[name].shape)
        assert t[name].dtype == np.float32, (name, t[name].dtype)
    with safe_open(weights_path, framework="numpy") as f:
        meta = f.metadata()
    assert meta["format"] == "etna.lbmpc_residual.v1", meta
    json.loads(meta["recordings"])

    io = json.load(open(io_path))
    x = np.asarray(io["inputs"], dtype=np.float64).reshape(-1, 10, 59)
    x = (x - t["standardization.feature_mean"]) / t["standardization.feature_std"]
    w_ih, w_hh = t["lstm.weight_ih_l0"].astype(np.float64), t["lstm.weight_hh_l0"].astype(np.float64)
    b = t["lstm.bias_ih_l0"].astype(np.float64) + t["lstm.bias_hh_l0"]
    h = np.zeros((x.shape[0], 25))
    c = np.zeros((x.shape[0], 25))
    for s in range(x.shape[1]):
        z = x[:, s, :] @ w_ih.T + h @ w_hh.T + b
        i, f, g, o = z[:, 0:25], z[:, 25:50], z[:, 50:75], z[:, 75:100]
        c = sigmoid(f) * c + sigmoid(i) * np.tanh(g)
        h = sigmoid(o) * np.tanh(c)
    d = np.maximum(h @ t["dense1.weight"].T + t["dense1.bias"], 0.0)
    e = d @ t["dense2.weight"].T + t["dense2.bias"]
    e = e * t["standardization.target_std"] + t["standardization.target_mean"]
    candle = np.asarray(io["candle"]).reshape(e.shape)
    err = np.max(np.abs(e - candle) / np.maximum(1.0, np.abs(e)))
    print(f"max |numpy - candle| (relative above 1) = {err:.2e}")
    assert err < 1e-5, err


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])

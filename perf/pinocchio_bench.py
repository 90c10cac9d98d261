#!/usr/bin/env python3
"""Pinocchio baseline for perf/src/bin/model_bench.rs.

Loads the same URDF and times rnea, crba, computeCoriolisMatrix,
computeJointJacobians and forwardKinematics the way the Rust bench does
(batches of calls over varied states, median and p99 of the per-call time in
ns). Prints one JSON object on stdout.

Calls go through Pinocchio's Python bindings, so each includes the binding
overhead (argument conversion, dispatch). That overhead is measured with the
same call on an empty model (nq = 0) and reported separately as
`binding_overhead_ns`; `corrected_median_ns` = median − overhead.

Also prints M, C, τ and g at a fixed state so that the Rust bench can check
that both libraries compute the same numbers.

Usage: pinocchio_bench.py URDF TIP [--smoke]
Requires `pip install pin`; exits with code 3 if pinocchio is missing.
"""

import json
import math
import sys
import time

try:
    import numpy as np
    import pinocchio as pin
except ImportError as e:  # pragma: no cover - depends on the machine
    print(json.dumps({"error": f"pinocchio not importable: {e}"}))
    sys.exit(3)


def configuration(model, angles):
    """Joint angles -> Pinocchio configuration (continuous joints are (cos, sin))."""
    out = []
    for joint, a in zip(list(model.joints)[1:], angles):
        if joint.nq == 2:
            out += [math.cos(a), math.sin(a)]
        else:
            out.append(a)
    return np.array(out)


def percentile(sorted_values, p):
    k = min(len(sorted_values) - 1, max(0, int(round(p / 100.0 * (len(sorted_values) - 1)))))
    return sorted_values[k]


def time_calls(fn, states, samples, batch):
    per_call = []
    n = len(states)
    k = 0
    for _ in range(samples):
        t0 = time.perf_counter_ns()
        for _ in range(batch):
            fn(*states[k])
            k = (k + 1) % n
        per_call.append((time.perf_counter_ns() - t0) / batch)
    per_call.sort()
    return {"median_ns": percentile(per_call, 50), "p99_ns": percentile(per_call, 99)}


def main():
    if len(sys.argv) < 3:
        print("usage: pinocchio_bench.py URDF TIP [--smoke]", file=sys.stderr)
        sys.exit(2)
    urdf, tip = sys.argv[1], sys.argv[2]
    smoke = "--smoke" in sys.argv[3:]
    samples, batch = (50, 10) if smoke else (2000, 50)

    model = pin.buildModelFromUrdf(urdf)
    data = model.createData()
    rng = np.random.default_rng(42)
    states = []
    for _ in range(256):
        q = configuration(model, rng.uniform(-math.pi, math.pi, model.nv))
        v = rng.uniform(-1.0, 1.0, model.nv)
        a = rng.uniform(-1.0, 1.0, model.nv)
        states.append((q, v, a))

    empty = pin.Model()
    empty_data = empty.createData()
    z = np.zeros(0)

    algorithms = {
        "rnea": (lambda q, v, a: pin.rnea(model, data, q, v, a), lambda: pin.rnea(empty, empty_data, z, z, z)),
        "crba": (lambda q, v, a: pin.crba(model, data, q), lambda: pin.crba(empty, empty_data, z)),
        "coriolis": (
            lambda q, v, a: pin.computeCoriolisMatrix(model, data, q, v),
            lambda: pin.computeCoriolisMatrix(empty, empty_data, z, z),
        ),
        "jacobian": (
            lambda q, v, a: pin.computeJointJacobians(model, data, q),
            lambda: pin.computeJointJacobians(empty, empty_data, z),
        ),
        "fk": (
            lambda q, v, a: pin.forwardKinematics(model, data, q),
            lambda: pin.forwardKinematics(empty, empty_data, z),
        ),
    }
    results = {}
    for name, (fn, overhead_fn) in algorithms.items():
        r = time_calls(fn, states, samples, batch)
        o = time_calls(lambda *_: overhead_fn(), [()], samples, batch)
        r["binding_overhead_ns"] = o["median_ns"]
        r["corrected_median_ns"] = max(r["median_ns"] - o["median_ns"], 0.0)
        results[name] = r

    # Numbers at one state for the cross-check.
    angles = [0.3, 2.5, 1.2, -0.5, 0.8, 1.1][: model.nv]
    qd = [0.1, -0.2, 0.3, -0.1, 0.2, 0.05][: model.nv]
    qdd = [0.5, -0.3, 0.2, 0.1, -0.4, 0.6][: model.nv]
    q = configuration(model, angles)
    v = np.array(qd)
    a = np.array(qdd)
    m = pin.crba(model, data, q)
    m = np.triu(m) + np.triu(m, 1).T
    c = pin.computeCoriolisMatrix(model, data, q, v).copy()
    tau = pin.rnea(model, data, q, v, a).copy()
    g = pin.computeGeneralizedGravity(model, data, q).copy()
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    tip_pos = data.oMf[model.getFrameId(tip)].translation.copy()

    print(
        json.dumps(
            {
                "pinocchio_version": pin.__version__,
                "nv": model.nv,
                "samples": samples,
                "batch": batch,
                "results": results,
                "check": {
                    "q": angles,
                    "qd": qd,
                    "qdd": qdd,
                    "mass_matrix": m.tolist(),
                    "coriolis_matrix": c.tolist(),
                    "tau": tau.tolist(),
                    "gravity": g.tolist(),
                    "tip_position": tip_pos.tolist(),
                },
            }
        )
    )


if __name__ == "__main__":
    main()

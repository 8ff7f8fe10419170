"""Model benchmark: serving-runtime latency of a gen3 c2g-HOF model on one thread.

Encode: 4,096 obstacle points -> generated weights (sort, subsample to points_expected, ONNX Runtime encoder);
target <= 10 ms. Value + gradient: f(q, g) and ∂f/∂q for a batch of 64 configurations and one goal; target
<= 0.2 ms. Median (and min) of ``repeats`` timed calls after a warm-up. Without a model directory a randomly
initialised gen3 model is built and exported first (needs torch; the timing does not depend on the weights).
"""

from __future__ import annotations

import tempfile
import time
from importlib import metadata
from pathlib import Path

import numpy as np

from benchmarks.report import machine_info, utc_now, write_report
from service import __version__
from service.model.runtime import C2GRuntime
from training.provenance import recorded_path

TARGETS_MS = {"encode_4096_points": 10.0, "value_and_gradient_batch_64": 0.2}
ENCODE_POINTS = 4096
BATCH = 64
WARM_UP = 20


def _timings_ms(function, repeats: int) -> dict:
    for _ in range(WARM_UP):
        function()
    samples = np.empty(repeats)
    for i in range(repeats):
        start = time.perf_counter()
        function()
        samples[i] = time.perf_counter() - start
    samples *= 1e3
    return {"median_ms": float(np.median(samples)), "min_ms": float(samples.min()),
            "p90_ms": float(np.percentile(samples, 90)), "repeats": repeats}


def _random_gen3_model(directory: Path) -> Path:
    """Export a seeded, randomly initialised gen3 C2GNet (default sizes) into ``directory`` -> the model dir."""
    import torch

    from training.export import export_run
    from training.model.checkpoint import save_checkpoint
    from training.model.network import C2GNet, model_config_for

    torch.set_num_threads(1)
    torch.manual_seed(0)
    (directory / "run").mkdir()
    config = model_config_for("gen3")
    network = C2GNet(config).eval()
    save_checkpoint(directory / "run", {"step": 0, "epoch": 0, "model_state": network.state_dict(),
                                        "model_config": config.to_dict(), "dataset_spec": "null"})
    return export_run(directory / "run", directory / "model").parent


def _measure(runtime: C2GRuntime, repeats: int) -> dict:
    config = runtime.config
    rng = np.random.default_rng(0)
    points = rng.uniform(-1.0, 1.0, (ENCODE_POINTS, config.point_dim))
    prepared = runtime.prepare_points(points)[None]
    weights = runtime.encode(points)
    lower, upper = np.array(config.lower_rad), np.array(config.upper_rad)
    q, g = rng.uniform(lower, upper, (BATCH, config.dof)), rng.uniform(lower, upper, config.dof)
    cost, grad = runtime.cost_and_gradient(weights, q, g)
    return {
        "encode_4096_points": _timings_ms(lambda: runtime.encode(points), repeats),
        "prepare_points_4096": _timings_ms(lambda: runtime.prepare_points(points), repeats),
        "onnx_encoder_only": _timings_ms(lambda: runtime.session.run(None, {"points": prepared}), repeats),
        "value_and_gradient_batch_64": _timings_ms(lambda: runtime.cost_and_gradient(weights, q, g), repeats * 5),
        "value_batch_64": _timings_ms(lambda: runtime.cost(weights, q, g), repeats * 5),
        "value_and_gradient_batch_1": _timings_ms(lambda: runtime.cost_and_gradient(weights, q[:1], g), repeats * 5),
        "finite": bool(np.isfinite(cost).all() and np.isfinite(grad).all()),
    }


def run_model_benchmark(model_dir: Path | None, json_path: Path, repeats: int = 200) -> int:
    """Time the runtime of ``model_dir`` (or of a fresh random gen3 model), print and write JSON; exit status 1
    if the model gave non-finite values."""
    with tempfile.TemporaryDirectory(prefix="c2g-bench-model-") as scratch:
        source = recorded_path(model_dir) if model_dir is not None else "random gen3 (seed 0, default sizes)"
        runtime = C2GRuntime.load(model_dir if model_dir is not None else _random_gen3_model(Path(scratch)),
                                  intra_op_threads=1)
        results = _measure(runtime, repeats)
    config = runtime.config
    report = {"benchmark": "model", "c2g_version": __version__, "model": source, "robot": config.robot,
              "kernels": config.kernels, "points_expected": config.points_expected, "threads": 1,
              "machine": machine_info(onnxruntime=metadata.version("onnxruntime")),
              "started": utc_now(), "results": results,
              "targets": {name: {"target_ms": target, "median_ms": results[name]["median_ms"],
                                 "met": results[name]["median_ms"] <= target} for name, target in TARGETS_MS.items()}}
    print(f"model: {source} ({config.robot}, K={config.kernels}, {config.points_expected} points expected)")
    for name, timing in results.items():
        if isinstance(timing, dict):
            print(f"  {name:28s} median {timing['median_ms']:8.3f} ms  min {timing['min_ms']:8.3f} ms")
    for name, check in report["targets"].items():
        print(f"  {name}: {check['median_ms']:.3f} ms (target <= {check['target_ms']:g} ms) "
              f"{'met' if check['met'] else 'MISSED'}")
    write_report(report, json_path)
    return 0 if results["finite"] else 1

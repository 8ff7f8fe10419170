"""Serving runtime of a c2g-HOF model: ONNX Runtime encoder, numpy cost-to-go and its analytic gradient.

numpy and onnxruntime only (no torch). The maths follows service.model.config: kernels
a_k = exp(-1/2 Σ_d ((x_d - c_kd) s_kd)^2) over x = [φ(q), φ(g)], then
f = cost_scale * softplus(relu(relu(a W1 + b1) W2 + b2) · w3 + b3) in rad.

Precision: features, kernel exponents and the chain rule through the kernels run in float64; the shared
layers (trained in float32) run in float32, which halves the matmul time. Results agree with torch float64
to ~1e-6 relative.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import onnxruntime as ort
from scipy.special import expit

from service.errors import InvalidConfigurationError, InvalidPointCloudError
from service.model.config import ModelConfig
from service.model.errors import ModelLoadError, WeightsMismatchError
from service.model.manifest import ENCODER_FILE, HEAD_FILE, Manifest, load_manifest

HEAD_KEYS = ("W1", "b1", "W2", "b2", "w3", "b3", "cost_scale")


@dataclass(frozen=True, eq=False)
class GeneratedWeights:
    """One workspace's generated RBF parameters: centres (K, input_dim) and inverse widths (K, input_dim) > 0,
    float64, read-only. Per-kernel products used by every evaluation are precomputed here once."""

    centres: np.ndarray
    inverse_widths: np.ndarray
    # -1/2 Σ_d s^2 (x - c)^2 = [x^2, x] @ quadratic + offset, per half (q, g) of x:
    _quadratic_q: np.ndarray = field(init=False, repr=False)  # (2 F, K): [-s^2/2; c s^2]^T over the q half
    _quadratic_g: np.ndarray = field(init=False, repr=False)  # (2 F, K), the g half
    _offset: np.ndarray = field(init=False, repr=False)  # (K,): -1/2 Σ_d c^2 s^2
    _backward_q: np.ndarray = field(init=False, repr=False)  # (K, 2 F): [c s^2, s^2] over the q half

    def __post_init__(self) -> None:
        centres = np.array(self.centres, dtype=np.float64)
        inverse_widths = np.array(self.inverse_widths, dtype=np.float64)
        if centres.ndim != 2 or centres.shape != inverse_widths.shape or centres.shape[1] % 2:
            raise WeightsMismatchError(f"centres and inverse_widths must both have shape (K, input_dim), input_dim "
                                       f"even; got {centres.shape} and {inverse_widths.shape}")
        squared = inverse_widths**2
        scaled = centres * squared
        f = centres.shape[1] // 2
        derived = {"centres": centres, "inverse_widths": inverse_widths,
                   "_quadratic_q": np.concatenate([-0.5 * squared[:, :f], scaled[:, :f]], axis=1).T.copy(),
                   "_quadratic_g": np.concatenate([-0.5 * squared[:, f:], scaled[:, f:]], axis=1).T.copy(),
                   "_offset": -0.5 * (scaled * centres).sum(axis=1),
                   "_backward_q": np.concatenate([scaled[:, :f], squared[:, :f]], axis=1)}
        for name, value in derived.items():
            value.flags.writeable = False
            object.__setattr__(self, name, value)

    @property
    def kernels(self) -> int:
        return self.centres.shape[0]


@dataclass(frozen=True)
class CostHeadWeights:
    """The shared layers after the kernels, float32 (as trained): W1 (K, H1), b1 (H1,), W2 (H1, H2), b2 (H2,),
    w3 (H2,), b3 and cost_scale (scalars, cost_scale in rad); W1T, W2T are contiguous transposes."""

    W1: np.ndarray
    b1: np.ndarray
    W2: np.ndarray
    b2: np.ndarray
    w3: np.ndarray
    b3: float
    cost_scale: float
    W1T: np.ndarray
    W2T: np.ndarray

    @classmethod
    def load(cls, path: Path, config: ModelConfig) -> CostHeadWeights:
        """Read head.npz and check every array's shape against ``config``; ModelLoadError otherwise."""
        kernels, (hidden1, hidden2) = config.kernels, config.head_widths
        expected = {"W1": (kernels, hidden1), "b1": (hidden1,), "W2": (hidden1, hidden2), "b2": (hidden2,),
                    "w3": (hidden2,), "b3": (), "cost_scale": ()}
        try:
            with np.load(path, allow_pickle=False) as archive:
                arrays = {key: np.asarray(archive[key], dtype=np.float32) for key in archive.files if key in expected}
        except (OSError, ValueError) as error:
            raise ModelLoadError(f"{path}: cannot read the head weights ({error}); expected an .npz archive") from None
        for key, shape in expected.items():
            if key not in arrays:
                raise ModelLoadError(f"{path}: missing array {key!r}; expected {', '.join(HEAD_KEYS)}")
            if arrays[key].shape != shape:
                raise ModelLoadError(f"{path}: {key} has shape {arrays[key].shape}; expected {shape} for this config")
            if not np.isfinite(arrays[key]).all():
                raise ModelLoadError(f"{path}: {key} holds NaN or inf; expected finite weights")
        arrays["W1T"], arrays["W2T"] = arrays["W1"].T.copy(), arrays["W2"].T.copy()
        for value in arrays.values():
            value.flags.writeable = False
        arrays["b3"], arrays["cost_scale"] = float(arrays["b3"]), float(arrays["cost_scale"])
        return cls(**arrays)


class _FeatureMap:
    """φ(q) of service.model.features, vectorised: angles = q @ P + phase (B, F); φ = sin(angles) on the
    continuous joints' columns (phase π/2 gives cos, 0 gives sin) and φ = angles, i.e. (q - centre) / half
    range, on the bounded ones."""

    def __init__(self, config: ModelConfig) -> None:
        self.dof, self.dim = config.dof, config.feature_dim
        self.projection = np.zeros((config.dof, config.feature_dim))  # P (dof, F)
        self.phase = np.zeros(config.feature_dim)
        self.periodic = np.zeros(config.feature_dim, dtype=bool)
        column = 0
        for j, (continuous, lower, upper) in enumerate(zip(config.continuous, config.lower_rad, config.upper_rad,
                                                           strict=True)):
            if continuous:
                self.projection[j, column:column + 2] = 1.0
                self.phase[column] = np.pi / 2
                self.periodic[column:column + 2] = True
                column += 2
            else:
                scale = 2.0 / (upper - lower)
                self.projection[j, column] = scale
                self.phase[column] = -scale * (upper + lower) / 2
                column += 1
        self.projection_t = self.projection.T.copy()

    def features(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """φ(q) (B, F) and the angles (B, F) that pullback needs, for q (B, dof) rad."""
        angles = q @ self.projection + self.phase
        return np.where(self.periodic, np.sin(angles), angles), angles

    def pullback(self, d_features: np.ndarray, angles: np.ndarray) -> np.ndarray:
        """∂f/∂q (B, dof) = ∂f/∂φ (B, F) · ∂φ/∂q: cos(angles) on periodic columns, the scale on bounded ones."""
        return (d_features * np.where(self.periodic, np.cos(angles), 1.0)) @ self.projection_t


COST_CHUNK = 4096
"""Rows ``C2GRuntime.cost`` evaluates at once."""


class C2GRuntime:
    """A loaded model: one ONNX Runtime session (built once) and the shared head, for one robot."""

    def __init__(self, manifest: Manifest, session: ort.InferenceSession, head: CostHeadWeights) -> None:
        self.manifest = manifest
        self.config = manifest.config
        self.session = session
        self.head = head
        self._features = _FeatureMap(manifest.config)

    @classmethod
    def load(cls, model_dir: str | os.PathLike, intra_op_threads: int = 1) -> C2GRuntime:
        """Verify ``model_dir`` (load_manifest) and build the encoder session with ``intra_op_threads`` threads."""
        manifest = load_manifest(model_dir)
        options = ort.SessionOptions()
        options.intra_op_num_threads = intra_op_threads
        options.inter_op_num_threads = 1
        options.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
        options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        encoder = manifest.path(ENCODER_FILE)
        try:
            session = ort.InferenceSession(str(encoder), sess_options=options, providers=["CPUExecutionProvider"])
        except Exception as error:  # onnxruntime raises its own exception types
            raise ModelLoadError(f"{encoder}: ONNX Runtime cannot load the encoder ({error})") from None
        _check_session(encoder, session, manifest.config)
        return cls(manifest, session, CostHeadWeights.load(manifest.path(HEAD_FILE), manifest.config))

    def prepare_points(self, points) -> np.ndarray:
        """Validate points (N, point_dim) in m (planar: (N, 3) with z dropped) and return exactly points_expected
        rows (points_expected, point_dim) float32: rows sorted lexicographically, then evenly subsampled or
        repeated cyclically. Order-independent; padding by repetition is exact for the max-pooled encoder."""
        cloud = _validate_points(points, self.config.point_dim)
        cloud = cloud[lexicographic_order(cloud)]
        expected, count = self.config.points_expected, len(cloud)
        if count > expected:
            cloud = cloud[np.linspace(0, count - 1, expected).round().astype(np.intp)]
        elif count < expected:
            cloud = cloud[np.arange(expected) % count]
        return np.ascontiguousarray(cloud)

    def encode(self, points) -> GeneratedWeights:
        """Generated weights for an obstacle cloud (N, point_dim) in m (see prepare_points)."""
        batch = self.prepare_points(points)[None]
        centres, inverse_widths = self.session.run(["centres", "inverse_widths"], {"points": batch})
        if not (np.isfinite(centres).all() and np.isfinite(inverse_widths).all()):
            raise InvalidPointCloudError(f"the encoder gave non-finite weights for this cloud (coordinates up to "
                                         f"{float(np.abs(batch).max()):.3g} m); expected points in the robot's "
                                         f"workspace, metres in its base frame")
        return GeneratedWeights(centres[0], inverse_widths[0])

    def cost(self, weights: GeneratedWeights, q, g) -> np.ndarray:
        """Cost-to-go f(q, g) (B,) in rad for q (B, dof) and g (dof,) or (B, dof), rad.

        Evaluated COST_CHUNK rows at a time: the working arrays grow with rows × kernels × inputs (about 14 KiB a
        row for gen3's model), so 100,000 pairs at once would take 1.4 GiB."""
        if not isinstance(q, np.ndarray) or q.ndim != 2 or len(q) <= COST_CHUNK:  # _evaluate validates the rest
            return self._evaluate(weights, q, g, gradient=False)[0]
        g = np.asarray(g)
        paired = g.ndim == 2 and len(g) == len(q)
        return np.concatenate([
            self._evaluate(weights, q[k:k + COST_CHUNK], g[k:k + COST_CHUNK] if paired else g, gradient=False)[0]
            for k in range(0, len(q), COST_CHUNK)])

    def cost_and_gradient(self, weights: GeneratedWeights, q, g) -> tuple[np.ndarray, np.ndarray]:
        """f(q, g) (B,) and ∂f/∂q (B, dof) (analytic), for q (B, dof) and g (dof,) or (B, dof), rad."""
        return self._evaluate(weights, q, g, gradient=True)

    def _evaluate(self, weights: GeneratedWeights, q, g, gradient: bool):
        config, head, features = self.config, self.head, self._features
        if weights.centres.shape != (config.kernels, config.input_dim):
            raise WeightsMismatchError(f"weights have shape {weights.centres.shape}; expected "
                                       f"({config.kernels}, {config.input_dim}) for this model")
        rows, batch = self._validate_queries(q, g)
        f = features.dim
        phi, angles = features.features(rows)  # q rows, then g rows (1 or B)
        quadratic = np.concatenate([phi * phi, phi], axis=1)
        log_kernels = quadratic[:batch] @ weights._quadratic_q
        log_kernels += quadratic[batch:] @ weights._quadratic_g + weights._offset
        # clamp: kernels below e^-80 would be float32 subnormals, which slow the matmuls; they are 0 to 1e-35
        kernels = np.exp(np.maximum(log_kernels, -80.0))  # (B, K) float64
        hidden1 = np.maximum(kernels.astype(np.float32) @ head.W1 + head.b1, 0.0)  # float32 from here
        hidden2 = np.maximum(hidden1 @ head.W2 + head.b2, 0.0)
        logit = (hidden2 @ head.w3).astype(np.float64) + head.b3
        cost = head.cost_scale * np.logaddexp(0.0, logit)
        if not gradient:
            return cost, None
        d_logit = (head.cost_scale * expit(logit)).astype(np.float32)  # ∂f/∂logit (B,)
        d_pre2 = np.outer(d_logit, head.w3) * (hidden2 > 0.0)
        d_pre1 = (d_pre2 @ head.W2T) * (hidden1 > 0.0)
        d_log = (d_pre1 @ head.W1T) * kernels  # ∂f/∂a_k · a_k (B, K) float64
        # ∂a_k/∂φ_d = -a_k s_kd^2 (φ_d - c_kd) over the q half
        both = d_log @ weights._backward_q
        d_features = both[:, :f] - phi[:batch] * both[:, f:]
        return cost, features.pullback(d_features, angles[:batch])

    def _validate_queries(self, q, g) -> tuple[np.ndarray, int]:
        """q (B, dof) and g (dof,) or (B, dof) stacked as rows (B + 1 or 2 B, dof) float64, and B."""
        dof, robot = self.config.dof, self.config.robot
        q, g = _numbers(q, "q", f"(B, {dof})"), _numbers(g, "g", f"({dof},) or (B, {dof})")
        if q.ndim != 2 or q.shape[1] != dof or q.shape[0] == 0:
            raise InvalidConfigurationError(f"q must have shape (B, {dof}) with B >= 1 for robot {robot!r}; "
                                            f"got shape {q.shape}")
        if g.shape == (dof,):
            g = g[None]
        elif g.shape != q.shape:
            raise InvalidConfigurationError(f"g must have shape ({dof},) or (B, {dof}) = {q.shape} matching q for "
                                            f"robot {robot!r}; got shape {g.shape}")
        rows = np.concatenate([q, g])
        if not np.isfinite(rows).all():
            name, array = ("q", q) if not np.isfinite(q).all() else ("g", g)
            bad = int(np.argmax(~np.isfinite(array).all(axis=1)))
            raise InvalidConfigurationError(f"{name} must be finite; row {bad} contains NaN or inf")
        return rows, len(q)


def _numbers(values, name: str, shape: str) -> np.ndarray:
    try:
        return np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise InvalidConfigurationError(f"{name} must be numbers of shape {shape} in rad: {error}") from None


def _validate_points(points, point_dim: int) -> np.ndarray:
    """Float32 (N, point_dim) copy of a finite cloud; for point_dim 2, (N, 3) input has its z dropped."""
    accepted = "(N, 2) or (N, 3)" if point_dim == 2 else f"(N, {point_dim})"
    try:
        with np.errstate(over="ignore", invalid="ignore"):  # beyond float32 range becomes inf, reported below
            cloud = np.asarray(points, dtype=np.float32)
    except (TypeError, ValueError) as error:
        raise InvalidPointCloudError(f"points must be a numeric array of shape {accepted} in m: {error}") from None
    if cloud.ndim != 2 or cloud.shape[1] not in ((2, 3) if point_dim == 2 else (point_dim,)):
        if cloud.size == 0:
            raise InvalidPointCloudError(f"point cloud is empty; expected at least 1 point of shape {accepted}")
        raise InvalidPointCloudError(f"points must have shape {accepted}; got {cloud.shape}")
    if cloud.shape[0] == 0:
        raise InvalidPointCloudError(f"point cloud is empty; expected at least 1 point of shape {accepted}")
    cloud = np.ascontiguousarray(cloud[:, :point_dim])
    bad_rows = ~np.isfinite(cloud).all(axis=1)
    if bad_rows.any():
        raise InvalidPointCloudError(f"points must be finite (within float32 range); {int(bad_rows.sum())} of "
                                     f"{len(cloud)} rows contain NaN or inf (first bad row index "
                                     f"{int(np.argmax(bad_rows))})")
    return cloud


def lexicographic_order(cloud: np.ndarray) -> np.ndarray:
    """Row order (N,) sorting a finite float32 cloud (N, 2 or 3) lexicographically, as np.lexsort(cloud.T[::-1])
    up to the order of identical rows (and -0.0 before +0.0).

    Fast path: one argsort of a uint64 key packing the first two columns as order-preserving integers;
    np.lexsort only when two rows share those but differ in z.
    """
    bits = cloud.view(np.uint32)
    ordered = np.where(bits >= np.uint32(0x80000000), ~bits, bits | np.uint32(0x80000000)).astype(np.uint64)
    key = (ordered[:, 0] << np.uint64(32)) | ordered[:, 1]
    order = np.argsort(key)
    if cloud.shape[1] == 3:
        sorted_key, z = key[order], ordered[order, 2]
        tied = sorted_key[1:] == sorted_key[:-1]
        if (tied & (z[1:] != z[:-1])).any():
            order = np.lexsort((ordered[:, 2], key))
    return order


def _check_session(path: Path, session: ort.InferenceSession, config: ModelConfig) -> None:
    """The encoder must take "points" (1, N, point_dim) and give "centres", "inverse_widths" (1, K, input_dim)."""
    inputs, outputs = session.get_inputs(), {o.name: o.shape for o in session.get_outputs()}
    if len(inputs) != 1 or inputs[0].name != "points" or inputs[0].shape[-1] != config.point_dim:
        found = [(i.name, i.shape) for i in inputs]
        raise ModelLoadError(f"{path}: encoder inputs {found}; expected one input 'points' (1, N, {config.point_dim})")
    expected = [1, config.kernels, config.input_dim]
    for name in ("centres", "inverse_widths"):
        if name not in outputs or (all(isinstance(d, int) for d in outputs[name]) and outputs[name] != expected):
            raise ModelLoadError(f"{path}: encoder outputs {outputs}; expected 'centres' and 'inverse_widths' "
                                 f"of shape {expected}")

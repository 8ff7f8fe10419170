"""load_manifest verifies everything a served model depends on; each failure names the file and what was expected."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from service.errors import C2GError
from service.model.config import ModelConfig
from service.model.errors import ModelLoadError
from service.model.manifest import (
    ENCODER_FILE,
    HEAD_FILE,
    MANIFEST_NAME,
    REQUIRED_KEYS,
    file_sha256,
    load_manifest,
    normalisation_for,
)
from service.robots import load_robot

REPO_ROOT = Path(__file__).resolve().parents[3]


def edit_manifest(model_dir: Path, change) -> None:
    path = model_dir / MANIFEST_NAME
    raw = json.loads(path.read_text())
    change(raw)
    path.write_text(json.dumps(raw))


def test_valid_manifest_loads_with_every_field(gen3_model_dir):
    manifest = load_manifest(gen3_model_dir)
    assert manifest.robot == "gen3" and manifest.config.robot == "gen3" and manifest.config.kernels == 12
    assert manifest.urdf_sha256 == load_robot("gen3").urdf_sha256
    assert manifest.points_expected == 64 and manifest.format_version == 1
    assert manifest.files == {ENCODER_FILE: file_sha256(gen3_model_dir / ENCODER_FILE),
                              HEAD_FILE: file_sha256(gen3_model_dir / HEAD_FILE)}
    assert manifest.normalisation["joint_half_ranges_rad"][1] == pytest.approx(2.24)
    assert manifest.normalisation["joint_centres_rad"][0] is None  # continuous joint: (cos, sin)
    assert manifest.held_out_metrics == {"rmse_rad": 0.1} and manifest.training["dataset_spec"]["robot"] == "gen3"
    assert manifest.created_utc and "numpy" in manifest.package_versions
    assert manifest.path(HEAD_FILE) == gen3_model_dir.resolve() / HEAD_FILE
    assert load_manifest(gen3_model_dir / MANIFEST_NAME) == manifest  # the manifest's own path works too


def test_corrupt_encoder_byte_is_named(gen3_model_dir):
    path = gen3_model_dir / ENCODER_FILE
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0x01
    path.write_bytes(bytes(data))
    with pytest.raises(ModelLoadError, match=r"encoder\.onnx: sha256 [0-9a-f]{64} does not match the manifest's"):
        load_manifest(gen3_model_dir)


def test_missing_head_is_named(gen3_model_dir):
    (gen3_model_dir / HEAD_FILE).unlink()
    with pytest.raises(ModelLoadError, match=r"head\.npz: missing; the manifest lists it with sha256"):
        load_manifest(gen3_model_dir)


def test_missing_manifest_and_bad_json(gen3_model_dir, tmp_path):
    with pytest.raises(ModelLoadError, match=r"no model manifest; expected manifest\.json"):
        load_manifest(tmp_path / "empty")
    (gen3_model_dir / MANIFEST_NAME).write_text('{"robot": "gen3",')
    with pytest.raises(ModelLoadError, match=r"manifest\.json: cannot read the manifest .*expected a JSON object"):
        load_manifest(gen3_model_dir)
    (gen3_model_dir / MANIFEST_NAME).write_text("[1, 2]")
    with pytest.raises(ModelLoadError, match="expected a JSON object; got list"):
        load_manifest(gen3_model_dir)


@pytest.mark.parametrize("key", REQUIRED_KEYS)
def test_missing_keys_are_listed(gen3_model_dir, key):
    edit_manifest(gen3_model_dir, lambda raw: raw.pop(key))
    with pytest.raises(ModelLoadError, match=f"missing keys {key}; expected all of"):
        load_manifest(gen3_model_dir)


def test_unknown_format_version(gen3_model_dir):
    edit_manifest(gen3_model_dir, lambda raw: raw.update(format_version=99))
    with pytest.raises(ModelLoadError, match="unknown format_version 99; expected 1"):
        load_manifest(gen3_model_dir)


def test_wrong_urdf_sha_is_rejected(gen3_model_dir):
    edit_manifest(gen3_model_dir, lambda raw: raw.update(urdf_sha256="0" * 64))
    with pytest.raises(ModelLoadError, match=f"URDF sha256 {'0' * 64}; robot 'gen3' URDF .* has sha256 "
                                             f"{load_robot('gen3').urdf_sha256}"):
        load_manifest(gen3_model_dir)


def test_unknown_robot_and_config_mismatches(gen3_model_dir):
    def rename(raw):
        raw["robot"] = raw["model_config"]["robot"] = "ur5"

    edit_manifest(gen3_model_dir, rename)
    with pytest.raises(ModelLoadError, match="unknown robot 'ur5'; expected one of: planar2, arm3, gen3"):
        load_manifest(gen3_model_dir)
    edit_manifest(gen3_model_dir, lambda raw: raw.update(robot="gen3"))
    with pytest.raises(ModelLoadError, match=r"model_config\.robot 'ur5' differs from robot 'gen3'"):
        load_manifest(gen3_model_dir)


def test_config_must_fit_the_robot(gen3_model_dir):
    edit_manifest(gen3_model_dir, lambda raw: raw["normalisation"].update(point_scale_m=2.0))
    with pytest.raises(ModelLoadError, match=r"normalisation .* does not match model_config"):
        load_manifest(gen3_model_dir)

    def all_continuous(raw):
        raw["model_config"]["continuous"] = [True] * 7
        raw["normalisation"] = normalisation_for(ModelConfig.from_dict(raw["model_config"]))

    edit_manifest(gen3_model_dir, all_continuous)
    with pytest.raises(ModelLoadError, match=r"robot 'gen3' expects dof 7, continuous \(True, False, True"):
        load_manifest(gen3_model_dir)


def test_listed_files_must_be_plain_names(gen3_model_dir):
    edit_manifest(gen3_model_dir, lambda raw: raw["files"].update({"../secret": "0" * 64}))
    with pytest.raises(ModelLoadError, match=r"'\.\./secret' is not a plain file name"):
        load_manifest(gen3_model_dir)
    edit_manifest(gen3_model_dir, lambda raw: raw["files"].pop(HEAD_FILE))
    with pytest.raises(ModelLoadError, match=r"'files' does not list head\.npz"):
        load_manifest(gen3_model_dir)


def test_model_load_error_is_a_domain_error():
    assert issubclass(ModelLoadError, C2GError)


PROBE = """
import sys
import numpy as np
from service.model.runtime import C2GRuntime
runtime = C2GRuntime.load(sys.argv[1])
weights = runtime.encode(np.random.default_rng(0).uniform(-1, 1, (100, 3)))
cost, grad = runtime.cost_and_gradient(weights, np.zeros((2, 7)), np.ones(7))
loaded = sorted(m for m in sys.modules if m == "torch" or m.startswith("torch."))
assert not loaded, loaded
print("no torch", grad.shape)
"""


def test_runtime_does_not_import_torch(gen3_model_dir):
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(REPO_ROOT), env.get("PYTHONPATH")]))
    result = subprocess.run([sys.executable, "-c", PROBE, str(gen3_model_dir)], cwd=REPO_ROOT, env=env,
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "no torch (2, 7)"

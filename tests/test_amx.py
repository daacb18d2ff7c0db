"""Keeping XNNPACK off Intel AMX (--no-amx, NAVSEG_NO_AMX=1): refused permission, same outputs.

Refusing AMX lasts for the life of a process, so everything that does it runs in a subprocess.
"""

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from conftest import REPO

from navseg_keras.export import convert
from navseg_keras.lite.runtime import amx
from navseg_keras.model.builders import build_navseg

linux_x86_64 = pytest.mark.skipif(not amx._is_linux_x86_64(), reason="AMX and its seccomp refusal are Linux x86-64 only")

# Loads the model, reports whether AMX permission is now refused, and saves the logits.
PROBE = """
import ctypes, json, sys
import numpy as np
from navseg_keras.lite.runtime import amx
from navseg_keras.lite.runtime import SegmentationRuntime
runtime = SegmentationRuntime(sys.argv[1], num_threads=1)
frame = np.random.default_rng(0).integers(0, 256, (1, *runtime.input_size, 3), dtype=np.uint8)
np.save(sys.argv[2], runtime.logits(frame))
libc = ctypes.CDLL(None, use_errno=True)
status = libc.syscall(158, 0x1023, 18)  # arch_prctl(ARCH_REQ_XCOMP_PERM, XFEATURE_XTILEDATA)
print(json.dumps({"denied": amx.amx_denied(), "status": status, "errno": ctypes.get_errno(),
                  "tensorflow": "tensorflow" in sys.modules}))
"""


@pytest.fixture(scope="module")
def int8_model(tmp_path_factory):
    path = tmp_path_factory.mktemp("amx") / "navseg_int8.tflite"
    calibration = np.random.default_rng(1).uniform(size=(4, 64, 128, 3)).astype(np.float32)
    path.write_bytes(convert(build_navseg((64, 128, 3), width=64), "int8", calibration))
    return path


def _python(args, env_extra=None):
    env = {key: value for key, value in os.environ.items() if key != amx.ENV_VAR}
    env.update(env_extra or {})
    return subprocess.run([sys.executable, *args], cwd=REPO, env=env, capture_output=True, text=True, timeout=300)


@linux_x86_64
def test_no_amx_refuses_the_permission_and_keeps_outputs_bit_identical(int8_model, tmp_path):
    runs = {}
    for label, env in (("default", None), ("no_amx", {amx.ENV_VAR: "1"})):
        result = _python(["-c", PROBE, str(int8_model), str(tmp_path / f"{label}.npy")], env)
        assert result.returncode == 0, result.stderr
        runs[label] = json.loads(result.stdout.strip().splitlines()[-1])
    assert runs["no_amx"]["denied"] and not runs["default"]["denied"]
    assert runs["no_amx"]["status"] == -1 and runs["no_amx"]["errno"] == 1  # EPERM, from the filter
    assert not runs["no_amx"]["tensorflow"]
    # AMX and AVX512-VNNI kernels accumulate the same integers: the logits match exactly.
    np.testing.assert_array_equal(np.load(tmp_path / "default.npy"), np.load(tmp_path / "no_amx.npy"))


@linux_x86_64
def test_refusing_amx_after_a_model_is_loaded_is_an_error(int8_model):
    code = ("from navseg_keras.lite.runtime import amx; from navseg_keras.lite.runtime import SegmentationRuntime\n"
            f"SegmentationRuntime({str(int8_model)!r})\n"
            "try:\n    amx.deny_amx()\nexcept amx.AmxError as error:\n    print(error)")
    result = _python(["-c", code])
    assert "before the first LiteRT model is loaded" in result.stdout, result.stdout + result.stderr


def test_refusing_amx_elsewhere_than_linux_x86_64_names_the_platform(monkeypatch):
    monkeypatch.setattr(amx, "_is_linux_x86_64", lambda: False)
    with pytest.raises(amx.AmxError, match="needs Linux on x86-64"):
        amx.deny_amx()
    assert not amx.has_amx() and amx.amx_state() == "absent"


@linux_x86_64
def test_profile_and_stream_clis_take_no_amx(int8_model, tmp_path):
    result = _python(["-m", "navseg_keras.profile", "--models", str(int8_model), "--threads", "1", "--runs", "2",
                      "--warmup", "1", "--no-memory", "--no-amx", "--out", str(tmp_path)])
    assert result.returncode == 0, result.stderr
    assert "XNNPACK on Intel AMX: denied" in result.stdout
    assert json.loads((tmp_path / "profile.json").read_text())[0]["amx"] == "denied"
    frames = tmp_path / "frames"
    frames.mkdir()
    import cv2

    for index in range(2):
        cv2.imwrite(str(frames / f"{index}.png"), np.full((48, 64, 3), 40 * index, np.uint8))
    result = _python(["-m", "navseg_keras.stream", "--model", str(int8_model), "--source", str(frames),
                      "--no-amx", "--summary-json", str(tmp_path / "summary.json")])
    assert result.returncode == 0, result.stderr
    assert json.loads((tmp_path / "summary.json").read_text())["frames_processed"] == 2

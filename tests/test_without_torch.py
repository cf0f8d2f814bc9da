"""The base install has no PyTorch: the README's main command, ``prgflow estimate`` and the default estimator
run on ONNX Runtime from the shipped graph; a command that needs PyTorch stops with one line naming the extra.

Each case runs in a fresh interpreter whose first import finder answers every ``import torch`` with
ModuleNotFoundError, as Python does where torch is not installed (and, unlike ``sys.modules["torch"] =
None``, leaves ``"torch" not in sys.modules``, which is what libraries such as SciPy check).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import cv2
import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
NO_TORCH = (
    "import sys\n"
    "class NoTorch:\n"
    "    def find_spec(self, name, path=None, target=None):\n"
    "        if name == 'torch' or name.startswith('torch.'):\n"
    "            raise ModuleNotFoundError(f'No module named {name!r}', name=name)\n"
    "sys.meta_path.insert(0, NoTorch())\n"
)


def _run_without_torch(code: str, tmp_path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", NO_TORCH + code + "\nassert 'torch' not in sys.modules"], capture_output=True, text=True, cwd=tmp_path,
                          env={**os.environ, "PYTHONPATH": ROOT}, timeout=600)


def _prgflow_without_torch(args: list[str], tmp_path) -> subprocess.CompletedProcess:
    return _run_without_torch(f"from prgflow.cli.main import main\nsys.exit(main({args!r}))", tmp_path)


def test_fly_runs_the_default_estimator_without_torch(tmp_path):
    out = tmp_path / "fly"
    res = _prgflow_without_torch(["fly", "--duration", "4", "--no-plot", "--out", str(out), "--json", "-"], tmp_path)
    assert res.returncode == 0, res.stderr
    rows = json.loads(res.stdout[res.stdout.index("{"):])["rows"]
    (row,) = rows
    assert row["estimator"] == "resnet4-t2s2-large@ort-fp32+lk"
    assert 0 < row["rmse_m"] < 0.05  # a 4 s circle: centimetres, as the full flight's 0.017 m
    assert (out / "table.txt").is_file()


def test_estimate_finds_a_known_shift_without_torch(tmp_path):
    img = cv2.imread(os.path.join(ROOT, "prgflow", "data", "photos", "brick.png"))
    cv2.imwrite(str(tmp_path / "a.png"), img[50:300, 50:300])
    cv2.imwrite(str(tmp_path / "b.png"), img[56:306, 53:303])  # content moves 3 px left and 6 px up
    res = _prgflow_without_torch(["estimate", "a.png", "b.png", "--json", "-"], tmp_path)
    assert res.returncode == 0, res.stderr
    est = json.loads(res.stdout[res.stdout.index("{"):])
    assert est["model"] == "resnet4-t2s2-large@ort-fp32+lk"
    np.testing.assert_allclose([est["tx_px"], est["ty_px"], est["s"]], [-3.0, -6.0, 0.0], atol=0.1)
    assert est["confidence"] > 0.5
    # the networks alone: the default cascade, every member from its shipped graph
    res = _prgflow_without_torch(["estimate", "a.png", "b.png", "--no-refine", "--json", "-"], tmp_path)
    assert res.returncode == 0, res.stderr
    est = json.loads(res.stdout[res.stdout.index("{"):])
    assert est["model"] == "resnet4-t2s2-large~vanilla4-t2s2-large-gamma2~vanilla4-t2s2-small-half-gamma2@ort-fp32"
    np.testing.assert_allclose([est["tx_px"], est["ty_px"]], [-3.0, -6.0], atol=1.5)


@pytest.mark.parametrize("args", [["train", "configs/examples/resnet4-t2s2-small-debian-photos.yaml"],
                                  ["estimate", "a.png", "a.png", "--model", "resnet4-t2s2-large"]])
def test_a_command_that_needs_torch_says_which_extra_in_one_line(tmp_path, args):
    cv2.imwrite(str(tmp_path / "a.png"), np.full((128, 128), 100, np.uint8))
    res = _prgflow_without_torch([a if not a.startswith("configs/") else os.path.join(ROOT, a) for a in args], tmp_path)
    assert res.returncode != 0
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "'torch'" in lines[0] and 'prgflow[torch]' in lines[0], res.stderr


def test_the_default_estimator_and_the_geometry_import_no_torch(tmp_path):
    code = ("from prgflow.estimators import create_estimator\nfrom prgflow.geometry import get_warp\n"
            "import prgflow.odometry.pipeline, prgflow.simulation\n"
            "e = create_estimator('resnet4-t2s2-large@ort-fp32+lk')\n"
            "print(e.card.kind, e.card.parts, get_warp('pseudo_similarity').to_matrix([0.1, 0.2, 0.3])[0, 0])")
    res = _run_without_torch(code, tmp_path)
    assert res.returncode == 0, res.stderr
    assert res.stdout.split()[0] == "refined" and "ort-fp32" in res.stdout
    assert res.stdout.split()[-1] == "1.1"


def test_the_pytorch_api_without_torch_names_the_extra_and_the_graph(tmp_path):
    code = ("import prgflow\n"
            "try:\n    prgflow.Estimator\nexcept prgflow.PRGFlowError as err:\n    print('refused:', err)\n"
            "print(prgflow.create_estimator('vanilla4-t2s2-small-half@ort-fp32').card.kind)")
    res = _run_without_torch(code, tmp_path)
    assert res.returncode == 0, res.stderr
    refused, kind = res.stdout.strip().splitlines()
    assert "prgflow[torch]" in refused and "create_estimator('resnet4-t2s2-large@ort-fp32')" in refused
    assert kind == "runtime"

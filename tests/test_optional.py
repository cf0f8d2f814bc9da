"""The lean install: optional packages are asked for by name, and the error names the pip extra.

A package is made "not installed" by putting ``None`` in ``sys.modules`` for it and
its submodules (what Python itself does for a module that must not be imported):
``import`` then raises ModuleNotFoundError and ``find_spec`` answers ``None``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tomllib

import numpy as np
import pytest

from prgflow import optional
from prgflow.errors import ConfigError, DataError, DeployError

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _pyproject() -> dict:
    with open(os.path.join(ROOT, "pyproject.toml"), "rb") as f:
        return tomllib.load(f)


def _hide(monkeypatch: pytest.MonkeyPatch, *tops: str) -> None:
    """Make the packages ``tops`` look not installed for the rest of the test."""
    for top in tops:
        for name in [m for m in sys.modules if m == top or m.startswith(top + ".")]:
            monkeypatch.setitem(sys.modules, name, None)
        monkeypatch.setitem(sys.modules, top, None)


def test_require_returns_the_module_and_names_the_extra_when_it_is_missing(monkeypatch):
    monkeypatch.setitem(optional.EXTRAS, "json", "fake")
    assert optional.require("json", "a test") is json
    assert optional.available("json")
    _hide(monkeypatch, "json")
    assert not optional.available("json")
    with pytest.raises(DeployError) as err:
        optional.require("json", "exporting a thing", DeployError)
    msg = str(err.value)
    assert msg.startswith("exporting a thing needs the optional package 'json', which is not installed")
    assert 'pip install "prgflow[fake]"' in msg and "\n" not in msg
    with pytest.raises(ConfigError, match=r"prgflow\[fake\]"):  # the default class
        optional.require("json.decoder", "decoding")


def test_a_broken_dependency_of_an_installed_package_is_not_reported_as_the_extra(monkeypatch, tmp_path):
    pkg = tmp_path / "prgflow_test_fakepkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("import prgflow_test_no_such_dependency\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setitem(optional.EXTRAS, "prgflow_test_fakepkg", "fake")
    with pytest.raises(ModuleNotFoundError, match="prgflow_test_no_such_dependency"):
        optional.require("prgflow_test_fakepkg", "a test")


def test_only_declared_optional_packages_are_asked_about():
    with pytest.raises(ConfigError, match="not an optional dependency"):
        optional.available("numpy")


def test_every_extra_named_by_an_error_is_declared_and_installs_its_module():
    extras = _pyproject()["project"]["optional-dependencies"]
    for module, extra in optional.EXTRAS.items():
        assert extra in extras, f"{module}: extra {extra!r} missing from pyproject.toml"
    # the distribution that provides each module is in its extra (directly, or through prgflow[onnx])
    provides = {"torch": "torch", "onnx": "onnx", "onnxruntime": "onnxruntime", "onnxscript": "onnxscript", "openvino": "openvino",
                "litert_torch": "litert-torch", "ai_edge_quantizer": "ai-edge-quantizer", "tensorboard": "tensorboard",
                "rosbags": "rosbags", "pymavlink": "pymavlink", "matplotlib": "matplotlib"}
    for module, dist in provides.items():
        assert any(req.startswith(dist) for req in extras[optional.EXTRAS[module]]), (module, dist)


def test_the_base_install_is_what_fly_needs_and_torch_is_an_extra():
    project = _pyproject()["project"]
    names = {req.split(">")[0].split("=")[0].split("<")[0].strip().lower() for req in project["dependencies"]}
    # prgflow fly runs the shipped graph under ONNX Runtime (tests/test_without_torch.py runs it without torch)
    assert names == {"numpy", "scipy", "opencv-python-headless", "onnxruntime", "safetensors", "pyyaml", "tqdm"}
    (torch_req,) = project["optional-dependencies"]["torch"]
    assert torch_req.startswith("torch>=") and "<" in torch_req  # a range the CPU wheel satisfies, not a pin
    for extra in ("onnx", "tflite", "all", "test"):  # what exports or trains brings PyTorch with it
        assert any("torch" in req for req in project["optional-dependencies"][extra]), extra
    assert "scikit-learn" not in json.dumps(project)  # nothing needs it any more


def test_onnx_export_without_onnx_is_one_line_naming_the_extra(monkeypatch, tmp_path):
    from prgflow.deploy.onnx_export import export_onnx
    from prgflow.models import create_model

    _hide(monkeypatch, "onnx")
    net = create_model("vanilla", "small", "PSx1", 1)
    with pytest.raises(DeployError, match=r'ONNX export needs the optional package .onnx.*pip install "prgflow\[onnx\]"'):
        export_onnx(net, str(tmp_path / "m.onnx"), 1)
    assert not (tmp_path / "m.onnx").exists()


def test_ort_runtime_without_onnxruntime_names_the_extra(monkeypatch, tmp_path):
    from prgflow.deploy.runner import RuntimeConfig, ort_session

    _hide(monkeypatch, "onnxruntime")
    with pytest.raises(DeployError, match=r"prgflow\[onnx\]"):
        ort_session(str(tmp_path / "m.onnx"), RuntimeConfig())


def test_plots_without_matplotlib_name_the_extra(monkeypatch, tmp_path):
    from prgflow.trajectory.plot import plot_trajectory

    _hide(monkeypatch, "matplotlib")
    t = np.arange(3.0)
    with pytest.raises(ConfigError, match=r'the trajectory plot needs .*pip install "prgflow\[plots\]"'):
        plot_trajectory(str(tmp_path / "p.png"), t, np.zeros((3, 3)), np.zeros((3, 3)), "t")
    assert not (tmp_path / "p.png").exists()


def test_rosbags_and_mavlink_without_their_packages_name_the_extras(monkeypatch, tmp_path):
    from prgflow.autopilot.mavlink_out import open_link
    from prgflow.simulation.rosbag import read_rosbag

    _hide(monkeypatch, "rosbags", "pymavlink")
    (tmp_path / "flight.bag").write_bytes(b"")  # it exists: what is missing is the package that reads it
    with pytest.raises(DataError, match=r"reading ROS bags needs .*prgflow\[ros\]"):
        read_rosbag(str(tmp_path / "flight.bag"), "/cam0/image_raw", "/imu0")
    with pytest.raises(ConfigError, match=r"the MAVLink link needs .*prgflow\[mavlink\]"):
        open_link("udpout:127.0.0.1:14550")


def test_openvino_without_openvino_names_the_extra(monkeypatch, tmp_path):
    from prgflow.deploy.openvino_runtime import openvino_runner_fn

    _hide(monkeypatch, "openvino")
    with pytest.raises(DeployError, match=r"prgflow\[openvino\]"):
        openvino_runner_fn(str(tmp_path / "m.onnx"), 1)


def test_the_cli_prints_the_missing_extra_as_one_line(monkeypatch, tmp_path, capsys):
    from prgflow.cli.main import main

    _hide(monkeypatch, "rosbags")
    bag = tmp_path / "flight.bag"
    bag.write_bytes(b"")
    assert main(["odometry", str(bag), "--estimator", "fft", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("prgflow odometry: error: ") and 'pip install "prgflow[ros]"' in err
    assert len(err.splitlines()) == 1


def test_importing_madgwick_loads_neither_torch_nor_opencv():
    code = ("import sys, json; import prgflow.odometry.madgwick; "
            "print(json.dumps(sorted(m for m in ('torch', 'cv2', 'scipy', 'prgflow.odometry.pipeline') if m in sys.modules)))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert json.loads(out.stdout) == []


def test_the_odometry_package_still_re_exports_its_names_lazily():
    import prgflow.odometry as odo
    from prgflow.odometry.madgwick import madgwick_batch
    from prgflow.odometry.pipeline import PipelineConfig

    assert odo.madgwick_batch is madgwick_batch and odo.PipelineConfig is PipelineConfig
    assert set(odo.__all__) <= set(dir(odo))
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        odo.nope  # noqa: B018


def test_training_without_tensorboard_warns_with_the_extra_and_still_trains(monkeypatch, tmp_path, caplog):
    import torch

    from prgflow.training import TrainConfig, train

    _hide(monkeypatch, "tensorboard")
    torch.set_num_threads(1)
    cfg = TrainConfig(arch="vanilla", size="small", warps="PSx1", source="procedural", val_source="procedural",
                      val_pairs=4, batch_size=2, steps_per_epoch=2, epochs=1, checkpoint_every=2, log_every=1,
                      threads=1, tensorboard=True, seed=3, out_dir=str(tmp_path / "run"))
    with caplog.at_level("WARNING", logger="prgflow.training.loop"):
        train(cfg, progress=False)
    assert any('TensorBoard logging needs' in r.getMessage() and 'prgflow[tensorboard]' in r.getMessage()
               for r in caplog.records)
    assert os.path.isfile(tmp_path / "run" / "train_log.csv") and not os.path.exists(tmp_path / "run" / "tb")

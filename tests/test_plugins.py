"""Plug-ins: an installed package with a front-end and a back-end registered through entry
points runs in ``hullslam run`` like a built-in, configured through the same schema."""

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import yaml

from hullslam import HullSlamError
from hullslam.plugins import registry
from hullslam.trajectory import read_tum

TOY = '''
"""A toy hullslam plug-in: constant-speed odometry and a back-end that chains it."""

from typing import ClassVar, Literal

import numpy as np
from pydantic import Field

from hullslam.backend.base import SourceUse
from hullslam.backend.baselines import OdometryOnly
from hullslam.config.backend import BackendConfigBase, OdometryOnlyConfig
from hullslam.config.base import StrictModel
from hullslam.constraints import Odometry
from hullslam.frontend.base import FrontendSummary
from hullslam.geometry.se3 import planar


class ConstantSpeedConfig(StrictModel):
    speed_mps: float = Field(0.1, gt=0)


class ConstantSpeed:
    """Odometry of a robot taken to drive straight ahead at a fixed speed."""

    name: ClassVar[str] = "constant_speed"
    produces: ClassVar[frozenset] = frozenset({Odometry})
    needs: ClassVar[frozenset] = frozenset()
    Config: ClassVar[type] = ConstantSpeedConfig
    config_key: ClassVar[str] = "constant_speed"
    switch: ClassVar[bool] = True
    per_backend: ClassVar[bool] = False

    def __init__(self, config):
        self.config, self.last, self.n = config, None, 0

    @classmethod
    def create(cls, config, context):
        return cls(config)

    def push(self, measurement):
        self.n += 1

    def constraints(self, keyframe):
        last, self.last = self.last, keyframe
        if last is None:
            return []
        step = self.config.speed_mps * (keyframe.t_s - last.t_s)
        cov = np.diag([1e-4] * 3 + [1e-2] * 3)
        return [Odometry(last.key, keyframe.key, planar(step, 0.0, 0.0), cov, self.name)]

    def summary(self):
        return FrontendSummary()


class ChainConfig(BackendConfigBase):
    name: Literal["toy_chain"] = "toy_chain"


class ToyChain(OdometryOnly):
    """Chains the constant-speed odometry."""

    name: ClassVar[str] = "toy_chain"
    Config: ClassVar[type] = ChainConfig

    def __init__(self, config=None):
        super().__init__(OdometryOnlyConfig(source="constant_speed"))

    @classmethod
    def create(cls, config, context):
        return cls(config)

    @classmethod
    def source_use(cls, config):
        return SourceUse(only=frozenset({"constant_speed"}))
'''


@pytest.fixture(scope="module")
def toy(tmp_path_factory):
    """The toy package as an installed distribution (a dist-info with its entry points) on
    a folder that PYTHONPATH points to."""
    site = tmp_path_factory.mktemp("site")
    (site / "toy_hullslam_plugin.py").write_text(TOY)
    info = site / "toy_hullslam_plugin-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: toy-hullslam-plugin\n"
                                   "Version: 0.1\n")
    (info / "entry_points.txt").write_text(textwrap.dedent("""\
        [hullslam.frontends]
        constant_speed = toy_hullslam_plugin:ConstantSpeed

        [hullslam.backends]
        toy_chain = toy_hullslam_plugin:ToyChain
        """))
    return site


def hullslam(site: Path, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(site), *sys.path])}
    return subprocess.run([sys.executable, "-c", "from hullslam.cli import main; main()",
                           "--quiet", *args], capture_output=True, text=True, env=env,
                          timeout=300)


def test_a_plug_in_front_end_and_back_end_run_like_built_ins(toy, tmp_path, tiny_recording):
    experiment = tmp_path / "toy.yaml"
    experiment.write_text(yaml.safe_dump({
        "name": "toy", "dataset": {"recording": str(tiny_recording)},
        "frontend": {"constant_speed": {"speed_mps": 0.1}},
        "sources": {"constant_speed": True, "sonar": False},
        "backends": [{"name": "toy_chain"}, {"name": "isam2", "label": "fused"}]}))
    out = tmp_path / "out"
    done = hullslam(toy, "run", str(experiment), "--out", str(out),
                    "--set", "frontend.constant_speed.speed_mps=0.2")
    assert done.returncode == 0, done.stderr
    assert "runs/toy_chain: toy_chain" in done.stdout
    chain = json.loads((out / "runs" / "toy_chain" / "run.json").read_text())
    assert chain["sources"] == ["constant_speed"]
    # The chain of the toy odometry: a straight line at the --set speed.
    est = read_tum(out / "runs" / "toy_chain" / "trajectory_est.tum")
    travelled = np.hypot(*(est.position[:, :2] - est.position[0, :2]).T)
    np.testing.assert_allclose(travelled, 0.2 * (est.t - est.t[0]), atol=1e-9)
    # iSAM2 takes the plug-in's odometry beside the built-in sources.
    fused = json.loads((out / "runs" / "fused" / "run.json").read_text())
    assert "constant_speed" in fused["sources"] and "wheels" in fused["sources"]
    # Its config section is validated like a built-in's.
    bad = hullslam(toy, "run", str(experiment), "--out", str(tmp_path / "bad"),
                   "--set", "frontend.constant_speed.sped_mps=0.2")
    assert bad.returncode == 1 and "frontend.constant_speed.sped_mps" in bad.stderr


def test_entry_point_errors_name_the_plug_in(toy, monkeypatch):
    monkeypatch.syspath_prepend(str(toy))
    assert registry([], "hullslam.backends")["toy_chain"].__name__ == "ToyChain"

    class Taken:
        name = "constant_speed"

    with pytest.raises(HullSlamError, match="hullslam.frontends:constant_speed: the name is "
                                            "taken"):
        registry([Taken], "hullslam.frontends")
    (toy / "toy_hullslam_plugin-0.1.dist-info" / "entry_points.txt").write_text(
        "[hullslam.frontends]\nbroken = toy_hullslam_plugin:NoSuchClass\n")
    try:
        with pytest.raises(HullSlamError, match="hullslam.frontends:broken .* failed to load"):
            registry([], "hullslam.frontends")
    finally:
        (toy / "toy_hullslam_plugin-0.1.dist-info" / "entry_points.txt").write_text(
            "[hullslam.frontends]\nconstant_speed = toy_hullslam_plugin:ConstantSpeed\n\n"
            "[hullslam.backends]\ntoy_chain = toy_hullslam_plugin:ToyChain\n")

"""Real sonar data through hullslam: the M1200d pings imported with the example import YAML,
drawn, and registered against copies of themselves shifted by known whole range bins and beams
(exact in polar space); the NKSID chips as labelled detector inputs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from hullslam.cli import main
from hullslam.config import load_config
from hullslam.frontend.registration import register
from hullslam.io import open_recording
from hullslam.io.importers import get_importer
from hullslam.io.importers.chips import load_chips

DATA = Path(__file__).parent / "data"
CONFIG = Path(__file__).parents[1] / "configs" / "import" / "oculus_m1200d.yaml"


@pytest.fixture(scope="module")
def m1200d(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("m1200d") / "rec"
    result = CliRunner().invoke(main, ["--quiet", "import", "oculus",
                                       str(DATA / "liboculus_m1200d" / "three_pings_8bit.raw"),
                                       "--out", str(out), "--config", str(CONFIG)])
    assert result.exit_code == 0, result.output
    return out


def test_imported_pings_are_drawn(m1200d, tmp_path):
    result = CliRunner().invoke(main, ["show", str(m1200d), "--frame", "2", "--out",
                                       str(tmp_path / "ping.png")])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "ping.png").stat().st_size > 20_000
    rec = open_recording(m1200d)
    assert rec.geometry.elevation_width_deg == 12.0 and rec.rate_hz == 10.0


# (beams, range bins): content motion of image 2 relative to image 1.
SHIFTS = [(3, 0), (0, 5), (-4, 7), (6, -9), (11, 23)]


@pytest.mark.parametrize("preset", ["default", "thesis"])
@pytest.mark.parametrize("other_ping", [False, True], ids=["copy", "next_ping"])
def test_real_pings_register_to_known_whole_bin_shifts(m1200d, preset, other_ping):
    """Two crops of the same ping (or of the next ping, with its own speckle) whose windows
    differ by whole bins: I2(r, c) = I1(r - ty, c - tx) exactly, with real sonar content."""
    rec = open_recording(m1200d)
    ping1, ping2 = rec.frame(0), rec.frame(1 if other_ping else 0)
    rows, cols, r0, c0 = 512, 192, 100, 32
    for tx, ty in SHIFTS:
        image1 = ping1[r0:r0 + rows, c0:c0 + cols]
        image2 = ping2[r0 - ty:r0 - ty + rows, c0 - tx:c0 - tx + cols]
        result = register(image1, image2, polar=True, preset=preset)
        assert result.tx_px == pytest.approx(tx, abs=0.05), (tx, ty)
        assert result.ty_px == pytest.approx(ty, abs=0.05), (tx, ty)


def test_nksid_chips_load_as_labelled_detector_inputs():
    chips = load_chips(DATA / "nksid_m750d")
    assert len(chips) == 10
    assert sorted({c.label for c in chips}) == ["big_propeller", "cylinder", "fishing_net",
                                                 "small_propeller", "soft_pipeline"]
    assert all(c.image.ndim == 2 and c.image.dtype == np.uint8 for c in chips)
    net = next(c for c in chips if c.label == "fishing_net" and c.path.name == "img_1.jpg")
    assert net.image.shape == (312, 60)


@pytest.mark.parametrize("path", sorted(CONFIG.parent.glob("*.yaml")), ids=lambda p: p.name)
def test_example_import_yamls_validate(path):
    kind = path.stem.split("_")[0]
    config = load_config(get_importer(kind).config_model, path)
    assert config.sonar is not None

"""The default synthetic ESD recording against the seed's recorded ESD figures (issue 22, item 1).

Every figure of the facts table (``../shared/seed/reference-implementation.md``, the seed's
figures, as :data:`cyclopt.data.esdfacts.ESD_FACTS`) is measured on ``default_taskspace(0)``,
the task that comes out of the real ingest pipeline, and checked within the tolerances stated
in docs/data.md (:data:`cyclopt.data.esdfacts.TOLERANCES`). The task is synthetic.
"""

import hashlib
import json
import tempfile
from pathlib import Path

import numpy as np
import pytest

from cyclopt.data.contact import impossible_poses
from cyclopt.data.esdfacts import ESD_FACTS, TOLERANCES, compare_figures, measure_figures
from cyclopt.data.synth import SEED_GRASPER_LOAD, SurgeonProfile, default_taskspace, esd_recording

#: esd_recording(0, preset="esd") files before issue 22 (main at 6a3b211), now preset "esd-legacy".
LEGACY_SHA256 = {
    "take.csv": "3d4f42802ea96eda06197f839bc06d22edfb536f4ec77caa20ab15f02e29612f",
    "ft.csv": "50948809477a6ec2e3b45d13d6c6a0fb209a3242cc45c4914af498814fff72d3",
    "pivot_left.csv": "edf056ab7df7bdcdb2b26db7914d2317664c5387c5d9720b25dee1d905cd5668",
    "pivot_right.csv": "2650d9b7d25b9daf18390cf0c8030f267a8e62bee84e3982ddf7b159387ec7bc",
    "ingest.json": "9d849a73f28d56271d2e0f9ac2e81ac3b4a9f46e596ab855208d964a4dc7b5e1",
}
#: Its truth (sample count, sums of positions / rotations / forces) and ingested sample counts at 6a3b211.
LEGACY_TRUTH = {"left": (16442, 1948.044552713895, 45299.99764999188, 9560.372641231155),
                "right": (16442, 1932.4398094941184, 43858.89801860263, 0.0)}


@pytest.fixture(scope="module")
def ts():
    return default_taskspace(0)


def test_every_figure_of_the_facts_table(ts):
    m = measure_figures(ts)
    assert compare_figures(m) == []
    # The same figures spelled out (the table's rows), so a failure names the number.
    for h, f in ESD_FACTS.items():
        g = m[h]
        assert np.allclose(g["extent"], f["extent"], atol=TOLERANCES["extent"])
        assert abs(g["yaw_mean"] - f["yaw_mean"]) <= TOLERANCES["yaw_mean"]
        assert 35 <= abs(g["yaw_mean"]) <= 55  # triangulation
        assert np.allclose(g["yaw_range"], f["yaw_range"], atol=TOLERANCES["range"])
        assert np.allclose(g["pitch_range"], f["pitch_range"], atol=TOLERANCES["range"])
        assert np.allclose(g["spread"][:2], f["spread"][:2], atol=TOLERANCES["spread_q"])
        assert abs(g["spread"][2] - f["spread"][2]) <= TOLERANCES["spread_max"]
        assert 4.0 <= g["x_distal"][0] and g["x_distal"][1] <= 37.0
        assert 25.0 <= g["radial_max"] <= 35.0
    assert m["left"]["y_max"] < -1.6 and m["right"]["y_min"] > 1.7
    # Each tool points to its own tips' side: the left one toward -y, the right one toward +y.
    assert np.all(ts["left"].rotations[:, 1, 0] < 0) and np.all(ts["right"].rotations[:, 1, 0] > 0)


def test_no_intersecting_pose(ts):
    rep = impossible_poses(ts)
    assert rep.n_synchronised > 10000 and rep.n_impossible == 0
    assert rep.min_gap_m > 0.2e-3  # not by a hair: the generator keeps 0.8 mm in its truth


def test_lesion_and_loads(ts):
    prof = SurgeonProfile()
    assert prof.lesion_diameter == pytest.approx(0.020)
    assert prof.lesion_center[0] > 0.10  # in front of the 100 mm scaffold
    f = np.linalg.norm(ts["left"].forces, axis=1)
    seed = np.linalg.norm(SEED_GRASPER_LOAD)
    assert 0.8 * seed < f.max() < 1.6 * seed  # the grasper's measured load, the seed's magnitude
    assert np.median(ts["left"].forces[f > 0.5, 2]) < 0  # lifting the flap: the tissue pulls the tip down
    assert np.all(ts["right"].forces == 0)  # the knife is not measured (its weight comes from the study)


def test_legacy_preset_reproduces_the_old_generator():
    d = Path(tempfile.mkdtemp(prefix="cyclopt-legacy-"))
    rec = esd_recording(0, d, preset="esd-legacy", write_truth=False)
    for name, digest in LEGACY_SHA256.items():
        data = (d / name).read_bytes()
        if name == "ingest.json":
            # The ingest options gained three registration keys since (a reference body, issue 22 item 4),
            # written at their defaults; without them the file is the old one byte for byte.
            opts = json.loads(data)
            assert {k: opts["registration"].pop(k) for k in ("reference", "reference_offset", "reference_rotation")} \
                == {"reference": None, "reference_offset": [0.0, 0.0, 0.0], "reference_rotation": [1.0, 0.0, 0.0, 0.0]}
            data = (json.dumps(opts, indent=2) + "\n").encode()
        assert hashlib.sha256(data).hexdigest() == digest, name
    for h, (n, p, r, f) in LEGACY_TRUTH.items():
        t = rec.truth[h]
        assert (len(t), float(t.positions.sum()), float(t.rotations.sum()), float(t.forces.sum())) == (n, p, r, f)
    # And the legacy task is the impossible one issue 22 describes.
    from cyclopt.data.pipeline import ingest

    rep = impossible_poses(ingest(rec.motive, rec.ft, rec.options))
    assert (rep.n_impossible, rep.n_synchronised) == (1236, 16382)

"""Vehicle description files: presets load exactly as specified; bad files name the field."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from rovpilot.exceptions import VehicleConfigError
from rovpilot.vehicle import VehicleModel, list_presets, load_preset, load_vehicle, loads_vehicle

PRESET_DIR = Path(__file__).resolve().parents[2] / "rovpilot" / "vehicle" / "presets"


def test_presets_listed() -> None:
    assert {"paper-rov", "bluerov2-heavy", "paper-rov-listed-mass"} <= set(list_presets())


def test_paper_rov_values() -> None:
    p = load_preset("paper-rov")
    assert p.mass == pytest.approx(35.73)
    assert p.weight == pytest.approx(350.49)
    assert p.buoyancy == pytest.approx(358.18)
    assert np.allclose(np.diag(p.inertia), [0.70, 2.18, 2.80])
    assert np.allclose(p.size, [1.1, 0.4, 0.6])
    assert p.thrusters.count == 8
    assert p.thrusters.groups == ("surge",) * 4 + ("heave",) * 2 + ("sway",) * 2
    assert p.thrusters.channels == tuple(range(9, 17))
    assert load_preset("paper-rov-listed-mass").mass == pytest.approx(21.07)


def test_paper_rov_authority_matches_spec() -> None:
    """Pure-axis authority with the pseudo-inverse at 16 V: X 206, Y 103, Z 103 N,
    K 12, M 32, N 38 N m (vehicle.md)."""
    B = VehicleModel(load_preset("paper-rov")).B
    pinv = np.linalg.pinv(B)
    expected = [205.6, 102.8, 102.8, 12.0, 31.9, 38.2]
    for dof, want in enumerate(expected):
        f = pinv[:, dof]
        authority = min(51.4 / f.max(), 39.9 / -f.min()) if f.min() < 0 else 51.4 / f.max()
        assert authority == pytest.approx(want, rel=0.01), dof


def test_bluerov2_heavy_values() -> None:
    p = load_preset("bluerov2-heavy")
    assert p.mass == pytest.approx(13.5)
    assert p.buoyancy == pytest.approx(997.0 * 9.81 * 0.0134)
    assert np.allclose(np.diag(p.added_mass), [6.36, 7.12, 18.68, 0.189, 0.135, 0.222])
    assert np.allclose(p.linear_damping, [13.7, 0, 33.0, 0, 0.8, 0])
    assert np.allclose(p.quadratic_damping, [141, 217, 190, 1.19, 0.47, 1.50])
    assert np.allclose(p.r_b, [0, 0, -0.01])
    # positions follow Rz(alpha) [0.156, 0.111, 0.085] and Rz(alpha) [0.12, 0.218, 0]
    alphas = [0.0, 5.05, 1.91, math.pi]
    for k, a in enumerate(alphas):
        c, s = math.cos(a), math.sin(a)
        want = [c * 0.156 - s * 0.111, s * 0.156 + c * 0.111, 0.085]
        assert np.allclose(p.thrusters.positions[k], want, atol=1e-6)
    for k, a in enumerate([0.0, 4.15, 1.01, math.pi]):
        c, s = math.cos(a), math.sin(a)
        want = [c * 0.12 - s * 0.218, s * 0.12 + c * 0.218, 0.0]
        assert np.allclose(p.thrusters.positions[4 + k], want, atol=1e-6)
        assert np.allclose(p.thrusters.directions[4 + k], [0, 0, 1])


def test_bluerov2_heavy_follows_ardusub_motor_convention() -> None:
    """ArduSub vectored_6dof (MOT_n_DIRECTION = 1): a positive pulse on motors 1-4
    (front-right, front-left, rear-right, rear-left) pushes aft-starboard, aft-port,
    forward-starboard, forward-port; on motors 5-8 it pushes down."""
    p = load_preset("bluerov2-heavy")
    pos, d = p.thrusters.positions, p.thrusters.directions
    corners = [(1, 1), (1, -1), (-1, 1), (-1, -1)]  # (sign x, sign y) of motors 1-4
    pushes = [(-1, 1), (-1, -1), (1, 1), (1, -1)]
    for k in range(4):
        assert tuple(np.sign(pos[k][:2]).astype(int)) == corners[k], k
        assert tuple(np.sign(d[k][:2]).astype(int)) == pushes[k], k
    assert np.all(d[4:, 2] > 0.99)


@pytest.mark.parametrize("name", ["paper-rov", "bluerov2-heavy", "paper-rov-listed-mass"])
def test_rank_b_is_six(name: str) -> None:
    assert np.linalg.matrix_rank(VehicleModel(load_preset(name)).B) == 6


def test_params_are_immutable() -> None:
    p = load_preset("paper-rov")
    with pytest.raises(ValueError):
        p.inertia[0, 0] = 1.0
    with pytest.raises(AttributeError):
        p.mass = 1.0  # type: ignore[misc]


def test_load_vehicle_from_file_and_unknown_preset(tmp_path: Path) -> None:
    text = (PRESET_DIR / "paper-rov.toml").read_text()
    f = tmp_path / "mine.toml"
    f.write_text(text.replace('name = "paper-rov"', 'name = "mine"'))
    assert load_vehicle(f).name == "mine"
    with pytest.raises(VehicleConfigError, match="unknown vehicle preset"):
        load_vehicle("no-such-vehicle")


def _edit(old: str, new: str) -> str:
    """The paper-rov preset with every occurrence of ``old`` replaced by ``new``."""
    text = (PRESET_DIR / "paper-rov.toml").read_text()
    assert old in text, old
    return text.replace(old, new)


@pytest.mark.parametrize(
    ("old", "new", "field", "reason"),
    [
        ("mass = 35.73", "mass = -1.0", "body.mass", "must be > 0"),
        ("mass = 35.73", "mass = 0", "body.mass", "must be > 0"),
        ("inertia = [0.70, 2.18, 2.80]", "inertia = [0.70, 0.0, 2.80]", "body.inertia",
         "must be > 0"),
        ("inertia = [0.70, 2.18, 2.80]", "inertia = [[1, 2, 0], [0, 1, 0], [0, 0, 1]]",
         "body.inertia", "symmetric"),
        ("inertia = [0.70, 2.18, 2.80]", "inertia = [[1, 2, 0], [2, 1, 0], [0, 0, 1]]",
         "body.inertia", "positive definite"),
        ("added_mass = [17.4, 19.5, 51.0, 0.51, 1.28, 1.68]",
         "added_mass = [17.4, 19.5, 51.0, 0.51, 1.28]", "hydrodynamics.added_mass", "shape"),
        ("added_mass = [17.4, 19.5, 51.0, 0.51, 1.28, 1.68]",
         "added_mass = [17.4, 19.5, -51.0, 0.51, 1.28, 1.68]", "hydrodynamics.added_mass",
         "must be > 0"),
        ("linear_damping = [12.0", "linear_damping = [-12.0", "hydrodynamics.linear_damping",
         ">= 0"),
        ("mass = 35.73 ", "mass = 35.73\ncolour = \"yellow\"", "body.colour", "unknown key"),
        ("[fluid]", "[fluids]\n[fluid]", "fluids", "unknown key"),
        ('name = "T1"\ngroup = "surge"', 'name = "T1"\ngroup = "surge"\nspin = 1',
         "thrusters.unit[0].spin", "unknown key"),
        ("mass = 35.73", 'mass = "heavy"', "body.mass", "must be a number"),
        ("direction = [0.0, 1.0, 0.0]", "direction = [1.0, 0.0, 0.0]", "thrusters.unit",
         "rank(B) = 5"),
        ("channel = 16", "channel = 9", "thrusters.unit[7].channel", "used twice"),
        ("format = 1", "format = 7", "format", "unsupported format"),
        ("supply_current_limit = 28.0", "supply_current_limit = 0.0",
         "thrusters.supply_current_limit", "must be > 0"),
    ],
)
def test_bad_vehicle_files_name_the_field(old: str, new: str, field: str, reason: str) -> None:
    with pytest.raises(VehicleConfigError) as info:
        loads_vehicle(_edit(old, new), source="bad.toml")
    err = info.value
    assert err.field == field, str(err)
    assert reason in err.reason, str(err)
    assert str(err).startswith("bad.toml")


def test_toml_syntax_error_has_line() -> None:
    with pytest.raises(VehicleConfigError) as info:
        loads_vehicle("name = \"x\"\n[body\nmass = 1\n", source="broken.toml")
    assert info.value.line == 2
    assert "broken.toml:2" in str(info.value)


def test_perturbed_scales_terms() -> None:
    p = load_preset("paper-rov")
    q = p.perturbed(mass=0.1, added_mass=-0.2, damping=0.3)
    assert q.mass == pytest.approx(p.mass * 1.1)
    assert np.allclose(q.inertia, p.inertia * 1.1)
    assert np.allclose(q.added_mass, p.added_mass * 0.8)
    assert np.allclose(q.quadratic_damping, p.quadratic_damping * 1.3)
    assert q.weight == p.weight and q.buoyancy == p.buoyancy
    with pytest.raises(ValueError):
        p.perturbed(mass=-1.5)

"""Parameter file loading and validation: good values load, bad ones are refused by name."""

import math

import numpy as np
import pytest
import yaml

from degwec_plant.params import ParameterError, default_params, load_params, params_from_mapping


def _document() -> dict:
    from importlib import resources

    text = resources.files("degwec_plant").joinpath("data/degwec_params.yaml").read_text()
    return yaml.safe_load(text)


def test_packaged_parameters_match_the_reference_values():
    p = default_params()
    assert p.inertia == pytest.approx(23155806.7)
    assert p.stiffness == pytest.approx(17164413.3041)
    assert p.damping == pytest.approx(2.0e6)
    assert p.u_max == 1089.0 and p.u_damage == 484.0
    assert p.leakage_R0 == pytest.approx(3437.5)
    assert p.capacitance_C0 == pytest.approx(0.013902545454545456)
    assert p.damage_exponent == 2.0
    np.testing.assert_allclose(p.initial_state, [0.1392, 0.0515, 314.4363, 94.1062, 190.4844])
    assert p.gamma_omega.shape == (200,) and p.gamma_values.shape == (200,)
    assert math.isclose(1.0 / p.inertia, 4.318571e-8, rel_tol=1e-6)


def test_radiation_model_is_passive_with_the_published_storage_and_dissipation():
    # Q_r B_r = C_r' and sym(Q_r A_r) = -S_r make Psi a storage function with dissipation
    # B_h delta^2 + z' S_r z: the energy balance the free-decay test relies on.
    p = default_params()
    np.testing.assert_allclose(p.radiation_Q @ p.radiation_B, p.radiation_C, rtol=1e-6)
    sym = 0.5 * (p.radiation_Q @ p.radiation_A + p.radiation_A.T @ p.radiation_Q)
    np.testing.assert_allclose(sym, -p.radiation_S, rtol=1e-6, atol=1e-9)


def test_arrays_are_read_only():
    p = default_params()
    with pytest.raises(ValueError):
        p.radiation_A[0, 0] = 1.0


@pytest.mark.parametrize(
    "section, key, value, message",
    [
        ("model", "inertia_kgm2", -1.0, "inertia = -1.0: expected a finite number > 0"),
        ("model", "inertia_kgm2", float("nan"), "model.inertia_kgm2 = nan"),
        ("model", "u_max_kV2", 400.0, "u_max = 400.0: expected u_max >= u_damage"),
        ("model", "radiation_A", [[1.0, 2.0], [3.0, 4.0]], "model.radiation_A has shape (2, 2)"),
        ("model", "deg_leakage_R0", "big", "model.deg_leakage_R0 = 'big': expected a number"),
        ("costs", "damage_exponent", 0.5, "damage_exponent = 0.5: expected >= 1"),
        ("model", "stiffnes_typo", 1.0, "unknown key model.stiffnes_typo"),
    ],
)
def test_invalid_values_are_refused_with_key_and_value(section, key, value, message):
    doc = _document()
    doc[section][key] = value
    with pytest.raises(ParameterError) as err:
        params_from_mapping(doc)
    assert message in str(err.value)


def test_missing_key_and_unknown_section_are_refused():
    doc = _document()
    del doc["model"]["stiffness_Nm_per_rad"]
    with pytest.raises(ParameterError, match="missing key model.stiffness_Nm_per_rad"):
        params_from_mapping(doc)
    doc = _document()
    doc["extra"] = {}
    with pytest.raises(ParameterError, match="unknown section"):
        params_from_mapping(doc)


def test_unsorted_gamma_table_is_refused():
    doc = _document()
    omega = doc["excitation_coefficient"]["omega_rad_s"]
    omega[3], omega[4] = omega[4], omega[3]
    with pytest.raises(ParameterError, match=r"omega_rad_s\[4\].*strictly increasing"):
        params_from_mapping(doc)


def test_file_errors_name_the_file(tmp_path):
    with pytest.raises(ParameterError, match="does not exist"):
        load_params(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("model: [unclosed\n")
    with pytest.raises(ParameterError, match="bad.yaml: malformed YAML"):
        load_params(bad)
    code = tmp_path / "code.yaml"
    code.write_text("model: !!python/object/apply:os.system ['true']\n")
    with pytest.raises(ParameterError):
        load_params(code)


def test_replace_validates():
    p = default_params()
    assert p.replace(damage_exponent=1.0).damage_exponent == 1.0
    with pytest.raises(ParameterError):
        p.replace(inertia=0.0)

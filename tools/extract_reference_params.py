#!/usr/bin/env python3
"""Regenerate ``degwec_plant/data/degwec_params.yaml`` from the paper's published parameter file.

The published MATLAB file (``PolySurge_inputs.mat`` of the public example that accompanies
Hoffmann et al., "Multi-Objective Model-Predictive Control for Dielectric Elastomer Wave
Harvesters") stores the model in state-space form with the state order
``[delta, theta, z1, z2, z3]``.  This script converts it into the physical parameters of the
paper's eq. (1) with the paper's state order ``[theta, delta, z]`` and writes them as YAML.

Usage::

    python tools/extract_reference_params.py PATH/TO/PolySurge_inputs.mat > params.yaml

Needs scipy (``scipy.io.loadmat``); the project itself never reads the .mat file at run time.
"""

import sys

import numpy as np
import scipy.io


def _fmt(value: float) -> str:
    return repr(float(value))


def _matrix(rows) -> str:
    return "[" + ", ".join("[" + ", ".join(_fmt(v) for v in row) + "]" for row in rows) + "]"


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    mat = scipy.io.loadmat(argv[1], squeeze_me=True, struct_as_record=False)
    a_c = np.asarray(mat["Ac"], dtype=float)
    inertia = float(mat["Mh"])
    c_r = -a_c[0, 2:] * inertia
    b_r = a_c[2:, 0]
    a_r = a_c[2:, 2:]
    gamma = mat["Gamma_lu"]
    out = [
        "# DEG-WEC flap model parameters (paper eq. (1), state x = [theta, delta, z1, z2, z3]).",
        "# Source: PolySurge_inputs.mat of the public example accompanying Hoffmann, Heib,",
        "# Rizzello, Moretti, Flasskamp: 'Multi-Objective Model-Predictive Control for Dielectric",
        "# Elastomer Wave Harvesters' (IFAC WC 2022).",
        "# Converted by tools/extract_reference_params.py",
        "# (C_r = -Ih * Ac[0, 2:], B_r = Ac[2:, 0], A_r = Ac[2:, 2:] of the file's state order).",
        "model:",
        f"  inertia_kgm2: {_fmt(inertia)}            # I_h incl. added mass at infinite frequency",
        f"  stiffness_Nm_per_rad: {_fmt(mat['Kh'])}  # K_h hydrostatic stiffness",
        f"  damping_Nms_per_rad: {_fmt(mat['Ch'])}   # B_h linear damping",
        f"  radiation_C: {_matrix([c_r])}   # C_r (1x3) [N m]",
        f"  radiation_B: {_matrix([[v] for v in b_r])}   # B_r (3x1)",
        f"  radiation_A: {_matrix(a_r)}   # A_r (3x3) [1/s]",
        f"  radiation_S: {_matrix(mat['S'])}   # S_r: z' S_r z radiated power [W]",
        f"  radiation_Q: {_matrix(mat['Q'])}   # Q_r: 0.5 z' Q_r z stored energy [J]",
        f"  deg_capacitance_C0: {_fmt(mat['C0'])}  # PTO torque -C0 theta v^2 [N m], v in V",
        f"  deg_leakage_R0: {_fmt(mat['R0'])}      # u / R0 [MW] with u in kV^2",
        f"  u_max_kV2: {_fmt(float(mat['Et_bd']) * 1e-6)}   # (E_bd h_l)^2, breakdown bound",
        f"  u_damage_kV2: {_fmt(float(mat['Et_dam']) * 1e-6)}  # (E_th h_l)^2, damage threshold",
        f"  theta_max_rad: {_fmt(mat['Theta'])}  # validity bound of the small-angle model",
        "costs:",
        "  energy_scale: 1.0e-6     # mechanical power terms [W] -> [MW], so J1 is in MJ",
        "  damage_scale: 1.0e-6     # alpha in eq. (4)",
        "  damage_exponent: 2.0     # public example: squared; paper eq. (4): 1",
        "initial_state:            # after 100 s of swing-in (public example)",
        "  theta_rad: 0.1392",
        "  delta_rad_s: 0.0515",
        "  z: [314.4363, 94.1062, 190.4844]",
        "excitation_coefficient:",
        "  # Gamma_F(omega) [N m / m] table; omega taken as angular frequency [rad/s].",
        "  omega_rad_s: [" + ", ".join(_fmt(v) for v in gamma.omega) + "]",
        "  gamma_Nm_per_m: [" + ", ".join(_fmt(v) for v in gamma.Gamma) + "]",
    ]
    print("\n".join(out))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))

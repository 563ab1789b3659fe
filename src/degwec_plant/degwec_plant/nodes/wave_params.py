"""Parameters that describe the sea, shared by the wave node and the plant node."""

from __future__ import annotations

from rclpy.node import Node

from degwec_ros.params import ParamSpec

WAVE_PARAMS = (
    ParamSpec("wave_record", "", "CSV of recorded excitation (time + torque columns); "
              "empty = Bretschneider generator", read_only=True),
    ParamSpec("wave_column", "", "column of wave_record, e.g. seed_4_Nm", read_only=True),
    ParamSpec("wave_seed", 1, "seed of the generated sea", low=0, read_only=True),
    ParamSpec("wave_scale", 1.0, "factor on the generated torque [-]", low=0.0,
              read_only=True),
    ParamSpec("sea_schedule", "", "YAML or CSV of sea states (t_s, Hs_m, Tp_s) the generated "
              "sea follows; empty = stationary sea", read_only=True),
    ParamSpec("t0", 0.0, "start time on the wave's time axis [s] (sim time of step 0)",
              read_only=True),
)


def wave_spec_from(node: Node, **forecast):
    """The :class:`~degwec_plant.wave_spec.WaveSpec` described by the wave parameters, with
    the forecast fields ``forecast`` (of the wave node; the plant node gives none)."""
    from degwec_plant.wave_spec import WaveSpec

    get = node.get_parameter
    return WaveSpec(record=get("wave_record").value, column=get("wave_column").value,
                    seed=int(get("wave_seed").value), scale=float(get("wave_scale").value),
                    sea_schedule=get("sea_schedule").value, **forecast)

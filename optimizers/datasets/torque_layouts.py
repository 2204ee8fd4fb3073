"""The torque env on random layouts, re-exported from its place,
:mod:`optimizers.common.torque_layouts` (where SAC's trainer can reach it too).

The torque datasets written before the move record this module as their env's entry point
(``optimizers.datasets.torque_layouts:TorqueLayoutEnv``), so it stays: importing it gives
the same class and registers the id.
"""

from optimizers.common.torque_layouts import (
    TORQUE_LAYOUTS_ENV_ID,
    TorqueLayoutEnv,
    layout_torque_scenario,
    play_torque_layouts,
)

__all__ = ["TORQUE_LAYOUTS_ENV_ID", "TorqueLayoutEnv", "layout_torque_scenario",
           "play_torque_layouts"]  # fmt: skip

"""Expert datasets in Minari's format and behaviour cloning from them.

:mod:`~optimizers.common.torque_layouts` (the torque env on random layouts, the env the
torque datasets record), :mod:`~optimizers.datasets.expert` (writing the datasets; the
command ``ua-datasets``) and :mod:`~optimizers.datasets.cloning` (a behaviour-cloning
baseline trained from them). docs/rl.md, "Expert datasets (Minari)", is the manual.
"""

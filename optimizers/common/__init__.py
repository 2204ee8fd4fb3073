"""What the solvers, the benchmark and the commands share and ua_env does not provide: reading
the TOML files packaged with :mod:`optimizers` (:mod:`~optimizers.common.packaged_toml`) and
writing a run's record files (:mod:`~optimizers.common.run_files`), and the torque env on
random layouts that SAC and the expert datasets share (:mod:`~optimizers.common.torque_layouts`).
It imports only ua_env.
"""

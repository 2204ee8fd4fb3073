"""Pictures of rollouts: pygame frames and animations (``render``) and matplotlib figures
(``plotting``). All optional dependencies. (The ``ua-replay`` command is
:mod:`optimizers.replay`; solver convergence figures are :mod:`optimizers.figures`.)"""

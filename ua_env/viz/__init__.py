"""Pictures of rollouts: pygame frames and animations (``render``), matplotlib figures
(``plotting``) and the ``ua-replay`` command (``replay``). All optional dependencies."""

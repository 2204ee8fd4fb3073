"""The compiled physics core: no gymnasium, no pymunk, no plotting.

``model`` turns a scenario into flat arrays; ``dynamics``, ``controllers``, ``vsdm`` and
``closest_points`` are the per-stage kernels; ``integrator`` steps them with RK4; ``outcome``
says how a rollout ends and how it is scored; ``jit`` holds the numba decorators. See
docs/architecture.md.
"""

# First, before any kernel can load numba's thread pool: the waiting policy of its threads.
from ua_env.physics import threads as _threads  # noqa: E402, F401

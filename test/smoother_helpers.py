"""The smoother configs the tests drive: the scenarios' force bound and obstacle by default.

The core config's own defaults have no bound and no obstacle (in a running system those are the
scenario's); the tests smooth the E1 bound ``contact_normal`` and the E2 sphere ``obstacle_1``
(r = 0.05 m) unless they say otherwise.
"""

from __future__ import annotations

from constraint_smoother.config import SmootherConfig

SCENARIO_IDS = dict(force_bound_ids=("contact_normal",), obstacle_ids=("obstacle_1",),
                    obstacle_radii=(0.05,))


def smoother_config(**kw) -> SmootherConfig:
    """SmootherConfig with ``SCENARIO_IDS`` unless given."""
    return SmootherConfig(**{**SCENARIO_IDS, **kw})

"""What a policy's action means: the control semantics a task chooses (``control`` key).

Kept in a module of its own, with no imports, so that task validation (which must not import
SUMO or numpy) and the environment read one definition.

* ``ceiling`` -- the paper's semantics (CityFlow's ``Vehicle::getNextSpeed``): the action is a
  desired next-step speed that SUMO's safety layer may lower (no-collision speed to the
  leader, red lights, right of way, the task's accel/decel bounds). The ``-v1`` tasks.
* ``direct`` -- the action is applied as is with SUMO's checks off: collisions and red-light
  violations are counted, not prevented ("learned safety", beyond the paper). The ``-v0``
  tasks, and any tasks file written before the key existed.
"""

from __future__ import annotations

#: Control semantics, in the order reports show them (the paper's first).
CONTROLS: tuple[str, ...] = ("ceiling", "direct")

#: What a task means when it does not say: ``direct``, so a tasks file written before the key
#: existed keeps its meaning (published task ids never change what they measure).
DEFAULT_CONTROL: str = "direct"

#: One line per control, for listings and report headers.
CONTROL_TITLES: dict[str, str] = {
    "ceiling": "ceiling control (the paper's: a policy's speed is capped by SUMO's safety layer)",
    "direct": "direct control (the policy's speed is applied as is; SUMO's checks off)",
}

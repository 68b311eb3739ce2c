"""What a policy's action means: the control semantics a task chooses (``control`` key).

Kept in a module of its own, with no imports, so that task validation (which must not import
SUMO or numpy), the environment and the report read one definition: each control is one
:class:`Control` entry of :data:`CONTROL_SPECS` with every text shown about it.

* ``ceiling`` -- the paper's semantics (CityFlow's ``Vehicle::getNextSpeed``): the action is a
  desired next-step speed that SUMO's safety layer may lower (no-collision speed to the
  leader, red lights, right of way, the task's accel/decel bounds). The ``-v1`` tasks.
* ``direct`` -- the action is applied as is with SUMO's checks off: collisions and red-light
  violations are counted, not prevented ("learned safety", beyond the paper). The ``-v0``
  tasks, and any tasks file written before the key existed.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Control:
    """One control semantics and what is said about it.

    Attributes:
        name: The ``control`` value in tasks.yaml.
        title: One line for listings and report headers.
        heading: Heading of its group on the HTML index.
        note: One sentence saying what it means (task pages, index groups).
    """

    name: str
    title: str
    heading: str
    note: str


#: Every control semantics, in the order reports show them (the paper's first).
CONTROL_SPECS: tuple[Control, ...] = (
    Control(
        "ceiling",
        "ceiling control (the paper's: a policy's speed is capped by SUMO's safety layer)",
        "Ceiling control (the paper's semantics)",
        "A policy's speed is a ceiling: SUMO's safety layer (safe speed to the leader, right "
        "of way, stop at red lights) may slow a vehicle below it, as CityFlow's did in the "
        "paper.",
    ),
    Control(
        "direct",
        "direct control (the policy's speed is applied as is; SUMO's checks off)",
        "Direct control (learned safety; beyond the paper)",
        "A policy's speed is applied as is, SUMO's safety checks off: collisions and "
        "red-light violations are counted, not prevented.",
    ),
)

#: Control names, in report order.
CONTROLS: tuple[str, ...] = tuple(c.name for c in CONTROL_SPECS)

#: What a task means when it does not say: ``direct``, so a tasks file written before the key
#: existed keeps its meaning (published task ids never change what they measure).
DEFAULT_CONTROL: str = "direct"

#: One line per control, for listings and report headers.
CONTROL_TITLES: dict[str, str] = {c.name: c.title for c in CONTROL_SPECS}

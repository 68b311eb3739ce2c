"""The base of the learners' environment wrappers: forward everything, override a little.

A learner that trains in the simulation often needs the environment seen slightly
differently (observations encoded, ``benchmark.learners.features.EncodedEnv``; actions in
window units, ``benchmark.learners.action.WindowActionEnv``) while everything else stays the
simulation's own: ``stats``, ``done``, ``close`` and, above all, attributes the simulation
reads back such as ``reward_fn``. :class:`ForwardingEnv` is that contract in one place, so
the wrappers cannot drift apart in what they forward.
"""

from __future__ import annotations

from typing import Any, ClassVar


class ForwardingEnv:
    """A wrapper whose unknown attributes are the wrapped env's, read and written.

    Subclasses name their own attributes in :attr:`own`; setting any other attribute sets it
    on the wrapped env (e.g. ``reward_fn``: the simulation reads it there).

    Args:
        env: The wrapped agent-batch environment.
    """

    #: Attributes that live on the wrapper itself (``env`` always does).
    own: ClassVar[tuple[str, ...]] = ()

    def __init__(self, env: Any) -> None:
        object.__setattr__(self, "env", env)

    def __getattr__(self, name: str) -> Any:
        # Only called for attributes not found on the wrapper: delegate to the wrapped env.
        return getattr(self.env, name)

    def __setattr__(self, name: str, value: Any) -> None:
        if name == "env" or name in self.own:
            object.__setattr__(self, name, value)
        else:
            setattr(self.env, name, value)

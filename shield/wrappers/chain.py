"""``find_wrapper``: the one search of a wrapper chain (``env.env.env...``) in the project."""

from __future__ import annotations

from typing import Any, TypeVar

W = TypeVar("W")

#: A wrapper chain longer than this is taken to be a cycle.
MAX_DEPTH = 1000


def find_wrapper(env: Any, cls: type[W]) -> W | None:
    """The outermost object of type ``cls`` in ``env``'s wrapper chain, ``env`` itself included.

    Follows ``.env`` (gymnasium's ``Wrapper.env``) from ``env`` inward, down to and including
    the innermost env; works for any object with an ``env`` attribute, gymnasium wrappers or not.

    Args:
        env: An env or wrapper.
        cls: The class (or a tuple of classes) to look for.

    Returns:
        The first instance found from the outside in, or None.

    Raises:
        ValueError: The chain does not end within :data:`MAX_DEPTH` links (a cycle).
    """
    e = env
    for _ in range(MAX_DEPTH):
        if e is None:
            return None
        if isinstance(e, cls):
            return e
        e = getattr(e, "env", None)
    raise ValueError(f"the wrapper chain of {type(env).__name__} is longer than {MAX_DEPTH} (a cycle?)")

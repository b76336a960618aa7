"""How objects made during a recompute get their view provider without the App side
importing the GUI: the workbench registers one function per object type at start-up
(`moldtools.gui.view_providers.register`), and `attach_view` calls it when there is a view."""

from __future__ import annotations

from typing import Callable

_ATTACH: dict[str, Callable] = {}


def register(object_type: str, attach: Callable) -> None:
    """`attach(view_object)` is called for every new object of `object_type` (its ObjectType)."""
    _ATTACH[object_type] = attach


def attach_view(obj) -> None:
    """Give `obj` its view provider, if the GUI is up and registered one for its type."""
    attach = _ATTACH.get(getattr(obj, "ObjectType", ""))
    if attach is not None and getattr(obj, "ViewObject", None) is not None:
        attach(obj.ViewObject)

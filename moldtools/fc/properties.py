"""Declarative properties and the stateless proxy base of every MoldTools document object.

Each class declares its properties once (`PROPERTIES`); they are added on creation and
re-applied in `onDocumentRestored`, so files saved by an older version gain new properties.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

# App::PropertyType bits (App/PropertyContainer.h), the same in FreeCAD 0.20 and 1.0.
PROP_READ_ONLY = 1
PROP_HIDDEN = 4
PROP_OUTPUT = 8  # changing it does not touch (mark for recompute) the object


@dataclass(frozen=True)
class Prop:
    """One property: FreeCAD type, name, group, tooltip; read-only ones are outputs."""

    type: str
    name: str
    group: str
    doc: str
    read_only: bool = False
    hidden: bool = False

    @property
    def attr(self) -> int:
        return (PROP_READ_ONLY | PROP_OUTPUT if self.read_only else 0) | (PROP_HIDDEN if self.hidden else 0)

    @property
    def editor_mode(self) -> int:
        return (1 if self.read_only else 0) | (2 if self.hidden else 0)


def ensure_properties(obj, props: tuple[Prop, ...]) -> None:
    """Add the missing properties and (re)apply their editor modes."""
    existing = set(obj.PropertiesList)
    for p in props:
        if p.name not in existing:
            obj.addProperty(p.type, p.name, p.group, p.doc, p.attr)
        obj.setEditorMode(p.name, p.editor_mode)


class Stateless:
    """Nothing of a proxy (App or view provider) is saved: its state lives in properties."""

    def dumps(self) -> None:
        return None

    def loads(self, state) -> None:
        return None

    # FreeCAD 0.20 calls these names; 1.0 calls dumps/loads.
    __getstate__ = dumps
    __setstate__ = loads


class StatelessProxy(Stateless):
    """App proxy base: declares `PROPERTIES`, adds them on creation and on restore. The
    Placement of an object with one is read-only: the design is made in the inputs' own
    coordinates, and a moved lumen or centerline would silently leave it behind."""

    PROPERTIES: tuple[Prop, ...] = ()

    def __init__(self, obj) -> None:
        obj.Proxy = self
        self.onDocumentRestored(obj)

    def onDocumentRestored(self, obj) -> None:
        ensure_properties(obj, self.PROPERTIES)
        if "Placement" in obj.PropertiesList:
            obj.setEditorMode("Placement", 1)


# per document: the highest number given to a name of each base in this session
_NUMBERED: dict[tuple[str, str], int] = {}


def fresh_name(doc, base: str) -> str:
    """A name `base`NNN never used in `doc` this session: FreeCAD removes an object removed
    during a recompute only later, by its name, and then takes a new object given that name
    with it (measured on 0.20: a part made again after its plane was disabled and enabled
    vanished with the recompute that made it)."""
    key = (doc.Name, base)
    used = [int(o.Name[len(base):]) for o in doc.Objects if o.Name.startswith(base) and o.Name[len(base):].isdigit()]
    n = max(used + [_NUMBERED.get(key, 0)]) + 1
    _NUMBERED[key] = n
    return f"{base}{n:03d}"


@contextmanager
def group_edit(group) -> Iterator[None]:
    """Objects added to or removed from `group` in the block, during its document's
    recompute: the group is left as touched as it was (an untouched one stays untouched, so
    nothing is recomputed again after the recompute that changed it)."""
    touched = "Touched" in group.State
    yield
    if not touched:
        group.purgeTouched()

"""Parse environment abstractions and check that a view matches its description.

The description format (what ``EnvAbstraction.describe`` returns)::

    class Torso:
        self.position : np.ndarray[(3,)]  # x, y, z in the world frame (m)
        self.pitch : float  # rotation about y (rad)
    class Env:
        self.torso : Torso
        def distance_to(self, point: np.ndarray) -> float:  # a method

- one ``class Name:`` per class; members are indented;
- ``self.<attr> : <type>  # comment`` or ``def <name>(self, ...) -> <type>:  # comment``;
- types: ``float``, ``int``, ``bool``, ``str``, ``np.ndarray[(d, ...)]`` (int or
  symbolic dims), ``torch.Tensor[(B, 3)]``, ``list[ClassName]``, ``dict``, or a
  class defined in the description;
- lines starting with ``#`` are free comments;
- the root class (the run-time ``self`` of reward code) is the last class.

``check_view(text, view)`` is the rule "the abstraction never lies": it lists
every described attribute or method that the view lacks or types differently.
"""

from __future__ import annotations

import numbers
import re
from dataclasses import dataclass, field
from typing import Any

__all__ = ["AttrDef", "MethodDef", "ClassDef", "Abstraction", "parse_description", "check_view", "AbstractionError"]


class AbstractionError(ValueError):
    """The description does not follow the format."""


@dataclass(frozen=True)
class AttrDef:
    name: str
    type: str
    comment: str = ""

    @property
    def shape(self) -> tuple[int | str, ...] | None:
        """The declared array shape, symbolic dims as strings; None if not an array."""
        m = _ARRAY.match(self.type)
        if not m:
            return None
        dims = [d.strip() for d in m.group("dims").split(",") if d.strip()]
        return tuple(int(d) if d.lstrip("-").isdigit() else d for d in dims)


@dataclass(frozen=True)
class MethodDef:
    name: str
    signature: str
    returns: str
    comment: str = ""


@dataclass
class ClassDef:
    name: str
    attrs: dict[str, AttrDef] = field(default_factory=dict)
    methods: dict[str, MethodDef] = field(default_factory=dict)

    def members(self) -> list[str]:
        return [*self.attrs, *self.methods]


@dataclass
class Abstraction:
    classes: dict[str, ClassDef]
    root: str

    def reachable(self) -> dict[str, str]:
        """Dotted paths from ``self`` (e.g. ``self.robot.ee_pose``) to their type names."""
        out: dict[str, str] = {}

        def walk(cls_name: str, prefix: str, seen: tuple[str, ...]) -> None:
            cls = self.classes[cls_name]
            for a in cls.attrs.values():
                path = f"{prefix}.{a.name}"
                out[path] = a.type
                inner = _list_item(a.type) or a.type
                if inner in self.classes and inner not in seen:
                    walk(inner, path + ("[i]" if _list_item(a.type) else ""), (*seen, inner))
            for m in cls.methods.values():
                out[f"{prefix}.{m.name}()"] = m.returns

        walk(self.root, "self", (self.root,))
        return out

    def classes_with(self, member: str) -> list[str]:
        """Names of the classes that declare ``member``."""
        return [c.name for c in self.classes.values() if member in c.attrs or member in c.methods]

    def all_members(self) -> set[str]:
        return {m for c in self.classes.values() for m in c.members()}


_CLASS = re.compile(r"^class\s+(?P<name>[A-Za-z_]\w*)\s*(\([^)]*\))?\s*:\s*(#.*)?$")
_ATTR = re.compile(r"^self\.(?P<name>[A-Za-z_]\w*)\s*:\s*(?P<type>[^#]+?)\s*(#\s*(?P<comment>.*))?$")
_METHOD = re.compile(
    r"^def\s+(?P<name>[A-Za-z_]\w*)\s*\((?P<args>[^)]*)\)\s*(->\s*(?P<ret>[^:#]+?))?\s*:\s*(#\s*(?P<comment>.*))?$"
)
_ARRAY = re.compile(r"^(np\.ndarray|numpy\.ndarray|torch\.Tensor)\s*\[\s*\((?P<dims>[^)]*)\)\s*\]$")


def _list_item(t: str) -> str | None:
    m = re.match(r"^list\[(\w+)\]$", t.strip())
    return m.group(1) if m else None


def parse_description(text: str) -> Abstraction:
    """Parse a description; raises :class:`AbstractionError` on lines it cannot read."""
    classes: dict[str, ClassDef] = {}
    current: ClassDef | None = None
    in_doc = False
    for lineno, raw in enumerate(text.splitlines(), 1):
        line = raw.rstrip()
        stripped = line.strip()
        if in_doc:
            if stripped.endswith('"""'):
                in_doc = False
            continue
        if not stripped or stripped.startswith("#"):
            continue
        if stripped.startswith('"""'):
            in_doc = not (len(stripped) > 3 and stripped.endswith('"""'))
            continue
        if not line[:1].isspace():
            m = _CLASS.match(stripped)
            if not m:
                raise AbstractionError(f"line {lineno}: expected 'class Name:' at top level, got {stripped!r}")
            current = ClassDef(m.group("name"))
            classes[current.name] = current
            continue
        if current is None:
            raise AbstractionError(f"line {lineno}: member outside a class: {stripped!r}")
        m = _ATTR.match(stripped)
        if m:
            current.attrs[m.group("name")] = AttrDef(m.group("name"), m.group("type").strip(), m.group("comment") or "")
            continue
        m = _METHOD.match(stripped)
        if m:
            current.methods[m.group("name")] = MethodDef(
                m.group("name"), m.group("args").strip(), (m.group("ret") or "None").strip(), m.group("comment") or ""
            )
            continue
        if stripped in {"pass", "..."}:
            continue
        raise AbstractionError(f"line {lineno}: cannot read member {stripped!r} of class {current.name}")
    if not classes:
        raise AbstractionError("the description declares no class")
    return Abstraction(classes, root=list(classes)[-1])


def _is_float(v: Any) -> bool:
    if isinstance(v, bool):
        return False
    if isinstance(v, numbers.Real):
        return True
    shape = getattr(v, "shape", None)
    return shape == () and getattr(getattr(v, "dtype", None), "kind", "") in "fiu"


def _check_value(path: str, type_str: str, value: Any, abst: Abstraction, problems: list[str], seen: set[int]) -> None:
    t = type_str.strip()
    m = _ARRAY.match(t)
    if m:
        is_torch = t.startswith("torch")
        if is_torch:
            if type(value).__module__.split(".")[0] != "torch":
                problems.append(f"{path}: declared {t}, got {type(value).__name__}")
                return
        else:
            import numpy as np

            if not isinstance(value, np.ndarray):
                problems.append(f"{path}: declared {t}, got {type(value).__name__}")
                return
        shape = tuple(value.shape)
        declared = AttrDef("x", t).shape or ()
        if len(shape) != len(declared):
            problems.append(f"{path}: declared shape {declared}, got {shape}")
            return
        for d, s in zip(declared, shape):
            if isinstance(d, int) and d != s:
                problems.append(f"{path}: declared shape {declared}, got {shape}")
                return
        return
    if t == "float":
        if not _is_float(value):
            problems.append(f"{path}: declared float, got {type(value).__name__}")
        return
    if t == "int":
        if isinstance(value, bool) or not isinstance(value, numbers.Integral):
            problems.append(f"{path}: declared int, got {type(value).__name__}")
        return
    if t == "bool":
        import numpy as np

        if not isinstance(value, (bool, np.bool_)):
            problems.append(f"{path}: declared bool, got {type(value).__name__}")
        return
    if t == "str":
        if not isinstance(value, str):
            problems.append(f"{path}: declared str, got {type(value).__name__}")
        return
    if t in {"dict", "Any", "object"} or t.startswith("dict["):
        return
    item = _list_item(t)
    if item is not None:
        if not isinstance(value, (list, tuple)):
            problems.append(f"{path}: declared {t}, got {type(value).__name__}")
            return
        for i, v in enumerate(value):
            _check_value(f"{path}[{i}]", item, v, abst, problems, seen)
        return
    if t in abst.classes:
        if id(value) in seen:
            return
        seen.add(id(value))
        _check_object(path, abst.classes[t], value, abst, problems, seen)
        return
    # Unknown types (e.g. "np.ndarray" without a shape, "Pose") are only checked for presence.


def _check_object(path: str, cls: ClassDef, obj: Any, abst: Abstraction, problems: list[str], seen: set[int]) -> None:
    for a in cls.attrs.values():
        p = f"{path}.{a.name}"
        try:
            value = getattr(obj, a.name)
        except AttributeError:
            problems.append(f"{p}: missing (declared {a.type} on class {cls.name})")
            continue
        except Exception as exc:  # a property that raises is a lie too
            problems.append(f"{p}: reading it raised {type(exc).__name__}: {exc}")
            continue
        _check_value(p, a.type, value, abst, problems, seen)
    for meth in cls.methods.values():
        p = f"{path}.{meth.name}()"
        fn = getattr(obj, meth.name, None)
        if fn is None:
            problems.append(f"{p}: missing method (declared on class {cls.name})")
        elif not callable(fn):
            problems.append(f"{p}: declared a method, got non-callable {type(fn).__name__}")


def check_view(text: str | Abstraction, view: Any) -> list[str]:
    """Every way in which ``view`` contradicts the description; empty means it does not lie."""
    abst = text if isinstance(text, Abstraction) else parse_description(text)
    problems: list[str] = []
    _check_object("self", abst.classes[abst.root], view, abst, problems, {id(view)})
    return problems

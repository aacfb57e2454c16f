"""Static (AST) checks of reward code, before anything of it runs.

``check_code(code, batched=...)`` parses the source and enforces:

- exactly one module-level ``def compute_dense_reward(self, action)``;
- imports only from the allow-list (:data:`ALLOWED_MODULES`, plus ``torch``
  for batched families);
- no ``open``/``exec``/``eval``/``compile``/``__import__``/``globals``/...;
- no dunder names or attributes (``().__class__``), no frame/code
  introspection attributes (``gi_frame``, ``f_globals``, ...), no private
  attributes except the code's own ``self._x`` state;
- ``getattr``/``setattr``/``delattr``/``hasattr`` only as direct calls with a
  literal, harmless attribute name;
- no bare ``except:`` / ``except BaseException`` (they would swallow the time
  limit).

``check_attributes(tree, abstraction)`` resolves ``self.a.b`` chains against
the environment abstraction and reports names the description does not have
(``attribute_hallucination``) or has on another class
(``class_attribute_misuse``).

Every failure is a :class:`~t2r_core.errors.RewardCodeError` with a message
that says what to change.
"""

from __future__ import annotations

import ast
import re
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

from t2r_core.errors import RewardCodeError, closest

__all__ = [
    "ALLOWED_MODULES",
    "BATCHED_MODULES",
    "FORBIDDEN_MODULES",
    "FORBIDDEN_NAMES",
    "FORBIDDEN_ATTRS",
    "REWARD_FN",
    "CheckedCode",
    "check_code",
    "check_attributes",
    "module_allowed",
    "import_verdict",
    "describe_member_error",
]

REWARD_FN = "compute_dense_reward"

#: Modules reward code may import (a module or any of its submodules).
#: ``typing`` and ``__future__`` are harmless and LLMs write them often.
ALLOWED_MODULES: tuple[str, ...] = (
    "numpy",
    "math",
    "scipy.spatial.distance",
    "scipy.spatial.transform",
    "transforms3d",
    "typing",
    "__future__",
)
#: Extra modules for batched (torch) families.
BATCHED_MODULES: tuple[str, ...] = ("torch",)

#: Submodules of allowed packages that are nonetheless refused (file I/O, C bindings, processes).
DENIED_SUBMODULES: tuple[str, ...] = (
    "numpy.ctypeslib",
    "numpy.f2py",
    "numpy.distutils",
    "numpy.testing",
    "torch.hub",
    "torch.utils",
    "torch.distributed",
    "torch.multiprocessing",
    "torch.package",
    "torch.ops",
    "torch.classes",
    "torch.library",
    "torch.cuda",
    "torch.jit",
    "torch.compiler",
    "torch.onnx",
    "torch.serialization",
)

#: Modules whose import is a sandbox violation (``forbidden``) rather than a wrong package.
FORBIDDEN_MODULES: frozenset[str] = frozenset(
    """os sys subprocess socket pathlib shutil ctypes importlib builtins io pickle cPickle threading _thread
    multiprocessing concurrent signal resource gc inspect marshal shelve tempfile glob fnmatch urllib http
    requests httpx aiohttp asyncio select selectors mmap fcntl pty tty termios posix nt code codeop runpy pdb
    bdb traceback types weakref sqlite3 ssl ftplib smtplib poplib imaplib telnetlib webbrowser platform
    sysconfig site zipimport pkgutil zipfile tarfile gzip bz2 lzma zlib shlex pwd grp spwd crypt ctypes.util
    atexit faulthandler tracemalloc sched queue xmlrpc socketserver wsgiref email mailbox cgi cgitb uuid
    secrets getpass logging warnings linecache tokenize dis opcode operator functools copyreg copy dill
    cloudpickle joblib psutil _posixsubprocess posixpath ntpath genericpath stat _io _socket _ssl _ctypes
    _pickle _signal _multiprocessing""".split()
)

#: Names that reward code may not mention at all.
FORBIDDEN_NAMES: frozenset[str] = frozenset(
    {
        "open",
        "exec",
        "eval",
        "compile",
        "__import__",
        "globals",
        "locals",
        "vars",
        "breakpoint",
        "input",
        "help",
        "exit",
        "quit",
        "dir",
        "memoryview",
        "__builtins__",
        "__loader__",
        "__spec__",
        "BaseException",
        "SystemExit",
        "KeyboardInterrupt",
        "GeneratorExit",
    }
)

#: Attribute names refused anywhere: file I/O of numpy/torch arrays, frame and code introspection, modules.
FORBIDDEN_ATTRS: frozenset[str] = frozenset(
    """tofile fromfile from_file dump memmap open_memmap load_library savetxt loadtxt genfromtxt fromregex savez
    savez_compressed ctypeslib f2py hub DataSource lib testing distutils cpp_extension
    gi_frame gi_code gi_yieldfrom gi_suspended cr_frame cr_code cr_await cr_origin ag_frame ag_code ag_await
    f_back f_globals f_locals f_builtins f_code f_trace f_lasti tb_frame tb_next tb_lasti co_code co_consts
    func_globals func_code func_closure mro im_func im_self
    os sys subprocess builtins shutil socket ctypes importlib pickle pathlib threading multiprocessing signal
    resource inspect marshal operator functools types gc weakref warnings linecache traceback io tempfile glob
    copyreg contextlib atexit faulthandler runpy pdb bdb posix nt _thread pty fcntl mmap sqlite3 ssl urllib
    http asyncio concurrent sysconfig pkgutil zipimport shelve dill cloudpickle attrgetter methodcaller""".split()
)

#: Attribute name prefixes refused anywhere: callbacks that library code would run later, outside the guard
#: (``tensor.register_hook``), and process-wide settings of numpy/torch.
FORBIDDEN_ATTR_PREFIXES: tuple[str, ...] = (
    "register_",
    "seterr",
    "setbufsize",
    "set_default_",
    "set_num_",
    "set_printoptions",
    "set_flush_denormal",
    "use_deterministic",
)

#: Attribute names refused on modules only (``np.save``, ``torch.load``).
MODULE_ONLY_ATTRS: frozenset[str] = frozenset({"save", "load", "fromstring", "frombuffer", "set_printoptions"})

_ATTR_FUNCS = ("getattr", "setattr", "delattr", "hasattr")
_DUNDER_IN_STR = re.compile(r"__[A-Za-z]\w*__")


def _err(error_type: str, message: str, node: ast.AST | None = None, **details: Any) -> RewardCodeError:
    line = getattr(node, "lineno", None)
    if line is not None:
        message = f"line {line}: {message}"
        details.setdefault("line", line)
    return RewardCodeError(error_type, message, **details)


def _allowed(batched: bool) -> tuple[str, ...]:
    return ALLOWED_MODULES + (BATCHED_MODULES if batched else ())


def module_allowed(name: str, *, batched: bool = False, parents_ok: bool = False) -> bool:
    """Whether module ``name`` is on the allow-list (``parents_ok``: also ``scipy``, ``scipy.spatial``)."""
    for d in DENIED_SUBMODULES:
        if name == d or name.startswith(d + "."):
            return False
    for a in _allowed(batched):
        if name == a or name.startswith(a + "."):
            return True
        if parents_ok and a.startswith(name + "."):
            return True
    return False


def import_verdict(name: str, fromlist: Iterable[str] = (), *, batched: bool = False) -> tuple[str, str] | None:
    """``None`` when ``from name import fromlist`` / ``import name`` is allowed, else ``(error_type, message)``."""
    allowed_txt = ", ".join(_allowed(batched))
    top = name.split(".")[0]
    fromlist = [f for f in fromlist if f != "*"] if fromlist else []
    if module_allowed(name, batched=batched):
        for part in name.split(".")[1:]:
            if part.startswith("_"):
                return "forbidden", f"private module {name!r} may not be imported; use the public API"
        return None
    if fromlist and module_allowed(name, batched=batched, parents_ok=True):
        bad = [f for f in fromlist if not module_allowed(f"{name}.{f}", batched=batched)]
        if not bad:
            return None
        return (
            "wrong_package",
            f"'from {name} import {', '.join(bad)}' is outside the allowed imports ({allowed_txt})",
        )
    if top in FORBIDDEN_MODULES or name in FORBIDDEN_MODULES:
        return (
            "forbidden",
            f"import of {name!r} is not allowed: reward code has no file, process or network access. "
            f"Allowed imports: {allowed_txt}",
        )
    if any(d == name or name.startswith(d + ".") for d in DENIED_SUBMODULES):
        return (
            "forbidden",
            f"import of {name!r} is not allowed (file I/O or native code). Allowed imports: {allowed_txt}",
        )
    if top == "scipy":
        return (
            "wrong_package",
            f"only scipy.spatial.distance (e.g. cdist) and scipy.spatial.transform (Rotation) may be imported, "
            f"not {name!r}; write 'from scipy.spatial.distance import cdist'",
        )
    if top == "torch" and not batched:
        return (
            "wrong_package",
            f"torch is only available to batched (vectorised) tasks; use numpy. Allowed: {allowed_txt}",
        )
    return "wrong_package", f"module {name!r} is not available to reward code; allowed imports: {allowed_txt}"


def _is_dunder(name: str) -> bool:
    return len(name) > 4 and name.startswith("__") and name.endswith("__")


@dataclass
class CheckedCode:
    """What the static checks learnt about a reward program."""

    tree: ast.Module
    function: ast.FunctionDef
    imports: list[str] = field(default_factory=list)  # modules to import
    self_attrs: set[str] = field(default_factory=set)  # attributes the code assigns on self


def _attr_chain(node: ast.AST) -> tuple[ast.AST, list[str]]:
    """``a.b.c`` -> (Name a, ['b', 'c'])."""
    parts: list[str] = []
    while isinstance(node, ast.Attribute):
        parts.append(node.attr)
        node = node.value
    return node, parts[::-1]


class _Checker(ast.NodeVisitor):
    def __init__(self, batched: bool) -> None:
        self.batched = batched
        self.module_aliases: dict[str, str] = {}  # local name -> module path
        self.imports: list[str] = []
        self.self_attrs: set[str] = set()
        self.parents: dict[int, ast.AST] = {}
        self.bound: set[str] = set()  # names the code binds itself
        self.imported: set[str] = set()  # names bound by imports (modules, library functions and classes)

    def run(self, tree: ast.Module) -> None:
        for parent in ast.walk(tree):
            for child in ast.iter_child_nodes(parent):
                self.parents[id(child)] = parent
            if isinstance(parent, ast.Name) and isinstance(parent.ctx, ast.Store):
                self.bound.add(parent.id)
            elif isinstance(parent, ast.arg):
                self.bound.add(parent.arg)
            elif isinstance(parent, ast.FunctionDef | ast.ClassDef):
                self.bound.add(parent.name)
        # imports first, so attribute checks know module aliases wherever they are
        for node in ast.walk(tree):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                self._check_import(node)
        self.visit(tree)

    # -- imports ----------------------------------------------------------------
    def _check_import(self, node: ast.Import | ast.ImportFrom) -> None:
        if isinstance(node, ast.Import):
            for a in node.names:
                # `import scipy.spatial.distance` binds `scipy`; its uses are checked in visit_Attribute
                verdict = import_verdict(a.name, batched=self.batched)
                if verdict:
                    raise _err(verdict[0], verdict[1], node, module=a.name)
                self.imports.append(a.name)
                self.imported.add(a.asname or a.name.split(".")[0])
                if a.asname:
                    self.module_aliases[a.asname] = a.name
                else:
                    self.module_aliases[a.name.split(".")[0]] = a.name.split(".")[0]
        else:
            if node.level:
                raise _err("forbidden", "relative imports are not allowed in reward code", node)
            mod = node.module or ""
            names = [a.name for a in node.names]
            if "*" in names and mod not in {"numpy", "math"}:
                raise _err("wrong_package", f"'from {mod} import *' is not allowed; import the names you use", node)
            verdict = import_verdict(mod, names, batched=self.batched)
            if verdict:
                raise _err(verdict[0], verdict[1], node, module=mod)
            for a in node.names:
                if a.name in FORBIDDEN_ATTRS or a.name in MODULE_ONLY_ATTRS or _is_dunder(a.name):
                    raise _err(
                        "forbidden", f"'from {mod} import {a.name}' is not allowed (file or native access)", node
                    )
                if a.name.startswith("_"):
                    raise _err("forbidden", f"private name {a.name!r} of {mod} may not be imported", node)
                self.imported.add(a.asname or a.name)
                full = f"{mod}.{a.name}"
                if module_allowed(full, batched=self.batched) and (a.name[:1].islower()):
                    self.module_aliases[a.asname or a.name] = full
            self.imports.append(mod)

    # -- names ------------------------------------------------------------------
    def visit_Constant(self, node: ast.Constant) -> None:
        if isinstance(node.value, str) and _DUNDER_IN_STR.search(node.value):
            raise _err(
                "forbidden",
                f"the string {node.value[:40]!r} names a dunder attribute; reward code may not use introspection",
                node,
            )

    def visit_Name(self, node: ast.Name) -> None:
        if node.id in FORBIDDEN_NAMES and (
            node.id not in self.bound
            or _is_dunder(node.id)
            or "Exit" in node.id
            or node.id in {"BaseException", "KeyboardInterrupt"}
        ):
            raise _err(
                "forbidden",
                f"{node.id!r} is not available to reward code (no file, exec or introspection access)",
                node,
                name=node.id,
            )
        if _is_dunder(node.id):
            raise _err("forbidden", f"dunder name {node.id!r} is not allowed in reward code", node, name=node.id)
        if node.id in _ATTR_FUNCS:
            parent = self.parents.get(id(node))
            if not (isinstance(parent, ast.Call) and parent.func is node):
                raise _err("forbidden", f"{node.id} may only be called directly, with a literal attribute name", node)
        self.generic_visit(node)

    def visit_Call(self, node: ast.Call) -> None:
        if isinstance(node.func, ast.Name) and node.func.id in _ATTR_FUNCS:
            fn = node.func.id
            if len(node.args) < 2 or node.keywords:
                raise _err("forbidden", f"{fn}() needs an object and a literal attribute name", node)
            name_node = node.args[1]
            if not (isinstance(name_node, ast.Constant) and isinstance(name_node.value, str)):
                raise _err(
                    "forbidden",
                    f"{fn}() with a computed attribute name is not allowed; write the attribute out (obj.name)",
                    node,
                )
            self._check_attr_name(name_node.value, node.args[0], node)
            if fn in {"setattr", "delattr"}:
                self._check_not_library(node.args[0], node)
            if fn == "setattr" and isinstance(node.args[0], ast.Name) and node.args[0].id == "self":
                self.self_attrs.add(name_node.value)
        self.generic_visit(node)

    # -- attributes -------------------------------------------------------------
    def _check_attr_name(self, attr: str, value: ast.AST, node: ast.AST) -> None:
        if _is_dunder(attr) or attr.startswith("__"):
            raise _err(
                "forbidden",
                f"dunder attribute {attr!r} is not allowed in reward code (no introspection)",
                node,
                name=attr,
            )
        if attr in FORBIDDEN_ATTRS:
            raise _err(
                "forbidden",
                f"attribute {attr!r} is not allowed in reward code (file, process or frame access)",
                node,
                name=attr,
            )
        if attr.startswith(FORBIDDEN_ATTR_PREFIXES):
            raise _err(
                "forbidden",
                f"{attr!r} is not allowed in reward code (callbacks and process-wide settings of the libraries)",
                node,
                name=attr,
            )
        root, chain = _attr_chain(value)
        on_module = isinstance(root, ast.Name) and root.id in self.module_aliases
        if on_module and attr in MODULE_ONLY_ATTRS:
            raise _err(
                "forbidden", f"{attr!r} of a module is file I/O and is not allowed in reward code", node, name=attr
            )
        if attr.startswith("_") and not (isinstance(value, ast.Name) and value.id == "self"):
            raise _err(
                "forbidden",
                f"private attribute {attr!r} is not allowed; use only the attributes of the environment "
                "abstraction (your own state may live on self._name)",
                node,
                name=attr,
            )

    def _check_not_library(self, target: ast.AST, node: ast.AST) -> None:
        root, chain = _attr_chain(target)
        while isinstance(root, ast.Subscript | ast.Attribute):
            root, more = _attr_chain(root.value if isinstance(root, ast.Subscript) else root)
        if isinstance(root, ast.Name) and root.id in self.imported:
            raise _err(
                "forbidden",
                f"reward code may not modify the library object {root.id!r} (it is shared by everything else)",
                node,
            )

    def visit_Attribute(self, node: ast.Attribute) -> None:
        self._check_attr_name(node.attr, node.value, node)
        if isinstance(node.ctx, ast.Store | ast.Del):
            self._check_not_library(node.value, node)
        if isinstance(node.value, ast.Name) and node.value.id == "self" and isinstance(node.ctx, ast.Store | ast.Del):
            self.self_attrs.add(node.attr)
        root, chain = _attr_chain(node)
        parent = self.parents.get(id(node))
        outermost = not isinstance(parent, ast.Attribute)
        if outermost and isinstance(root, ast.Name) and root.id in self.module_aliases:
            dotted = ".".join([self.module_aliases[root.id], *chain])
            top = dotted.split(".")[0]
            if top == "scipy":
                ok = any(
                    dotted == a or dotted.startswith(a + ".") or a.startswith(dotted + ".")
                    for a in _allowed(self.batched)
                )
                if not ok:
                    raise _err(
                        "wrong_package",
                        f"{dotted!r} is outside the allowed scipy modules (scipy.spatial.distance, "
                        "scipy.spatial.transform)",
                        node,
                    )
            for d in DENIED_SUBMODULES:
                if dotted == d or dotted.startswith(d + "."):
                    raise _err("forbidden", f"{dotted!r} is not allowed in reward code", node)
        self.generic_visit(node)

    # -- statements -------------------------------------------------------------
    def visit_ExceptHandler(self, node: ast.ExceptHandler) -> None:
        types = []
        if node.type is None:
            raise _err(
                "forbidden",
                "a bare 'except:' is not allowed (it would swallow the time limit); catch specific exceptions",
                node,
            )
        types = node.type.elts if isinstance(node.type, ast.Tuple) else [node.type]
        for t in types:
            if isinstance(t, ast.Name) and t.id == "BaseException":
                raise _err("forbidden", "'except BaseException' is not allowed; catch Exception subclasses", node)
        self.generic_visit(node)

    def visit_AsyncFunctionDef(self, node: ast.AsyncFunctionDef) -> None:
        raise _err("forbidden", "async functions are not allowed in reward code", node)

    def visit_Yield(self, node: ast.Yield) -> None:
        raise _err(
            "forbidden",
            "generator functions (yield) are not allowed in reward code: their cleanup would run outside the guard",
            node,
        )

    def visit_YieldFrom(self, node: ast.YieldFrom) -> None:
        self.visit_Yield(node)  # type: ignore[arg-type]

    def visit_ClassDef(self, node: ast.ClassDef) -> None:
        # a class's special methods (__del__, __float__, __getattr__, ...) would run later, outside the guard
        raise _err(
            "forbidden",
            f"class definitions ({node.name!r}) are not allowed in reward code; write helper functions instead",
            node,
        )

    def visit_Global(self, node: ast.Global) -> None:
        self.generic_visit(node)


def _check_signature(tree: ast.Module) -> ast.FunctionDef:
    defs = [n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef) and n.name == REWARD_FN]
    sig = f"def {REWARD_FN}(self, action) -> float"
    if not defs:
        raise RewardCodeError("bad_signature", f"the code does not define `{sig}`; write exactly that function")
    if len(defs) > 1:
        lines = ", ".join(str(d.lineno) for d in defs)
        raise RewardCodeError(
            "bad_signature", f"{REWARD_FN} is defined {len(defs)} times (lines {lines}); keep exactly one", lines=lines
        )
    fn = defs[0]
    if fn not in tree.body:
        raise _err(
            "bad_signature",
            f"{REWARD_FN} must be a module-level function `{sig}`, not nested in a class or function",
            fn,
        )
    if isinstance(fn, ast.AsyncFunctionDef):
        raise _err("bad_signature", f"{REWARD_FN} must be a plain function `{sig}`, not async", fn)
    if fn.decorator_list:
        raise _err("bad_signature", f"{REWARD_FN} must not be decorated; write `{sig}`", fn)
    args = fn.args
    positional = [a.arg for a in args.posonlyargs + args.args]
    n_defaults = len(args.defaults)
    required = positional[: len(positional) - n_defaults]
    if positional[:2] != ["self", "action"] or len(required) > 2:
        got = ", ".join(positional + ([f"*{args.vararg.arg}"] if args.vararg else []))
        raise _err("bad_signature", f"{REWARD_FN}({got}) has the wrong parameters; write `{sig}`", fn)
    for a, d in zip(args.kwonlyargs, args.kw_defaults):
        if d is None:
            raise _err(
                "bad_signature", f"{REWARD_FN} keyword-only parameter {a.arg!r} needs a default; write `{sig}`", fn
            )
    return fn


def check_code(code: str, *, batched: bool = False) -> CheckedCode:
    """Parse and statically check reward code; raises :class:`RewardCodeError` or returns what it learnt."""
    if not isinstance(code, str) or not code.strip():
        raise RewardCodeError("no_code", "there is no code to check")
    try:
        tree = ast.parse(code, filename="<reward>")
    except SyntaxError as exc:
        where = f"line {exc.lineno}" + (f", column {exc.offset}" if exc.offset else "")
        text = (exc.text or "").rstrip()
        msg = f"{where}: {exc.msg}" + (f"\n    {text}" if text else "")
        raise RewardCodeError("syntax_or_shape", f"syntax error at {msg}", line=exc.lineno) from None
    checker = _Checker(batched)
    checker.run(tree)
    fn = _check_signature(tree)
    return CheckedCode(tree=tree, function=fn, imports=checker.imports, self_attrs=checker.self_attrs)


# ----------------------------------------------------------------------------- abstraction


def _class_type(type_str: str, classes: dict[str, Any]) -> tuple[str | None, bool]:
    """(class name, is_list) of an attribute type, or (None, False)."""
    t = type_str.strip()
    if t in classes:
        return t, False
    if t.startswith("list[") and t.endswith("]") and t[5:-1].strip() in classes:
        return t[5:-1].strip(), True
    return None, False


def _paths_to(abst: Any, target: str) -> list[str]:
    """Access paths from ``self`` to instances of class ``target`` (shortest first)."""
    out: list[str] = []
    queue: list[tuple[str, str, tuple[str, ...]]] = [(abst.root, "self", (abst.root,))]
    while queue:
        cls_name, path, seen = queue.pop(0)
        if cls_name == target:
            out.append(path)
            continue
        for a in abst.classes[cls_name].attrs.values():
            inner, is_list = _class_type(a.type, abst.classes)
            if inner and inner not in seen:
                queue.append((inner, f"{path}.{a.name}" + ("[i]" if is_list else ""), (*seen, inner)))
    return out


def describe_member_error(abst: Any, owner: str, member: str, expr: str) -> tuple[str, str, dict[str, Any]]:
    """Classify ``expr`` (``self.x.member``) where class ``owner`` lacks ``member``.

    Returns ``(error_type, message, details)``: ``class_attribute_misuse`` when another class of the
    abstraction has ``member`` (saying which, and how to reach it), else ``attribute_hallucination``
    with the closest valid names of ``owner``.
    """
    cls = abst.classes[owner]
    valid = sorted(cls.members())
    others = [c for c in abst.classes_with(member) if c != owner]
    if others:
        where = []
        for c in others:
            paths = _paths_to(abst, c)
            where.append(f"{c} (reach it as {paths[0]}.{member})" if paths else c)
        msg = (
            f"`{expr}`: {member!r} is not an attribute of {owner} but of {', '.join(where)}. "
            f"Never use an attribute of another class; {owner} has: {', '.join(valid) or '(nothing)'}"
        )
        return "class_attribute_misuse", msg, {"name": member, "owner": owner, "classes": others, "valid": valid}
    near = closest(member, valid) or closest(member, sorted(abst.all_members()))
    msg = f"`{expr}`: {owner} has no attribute {member!r} (it is not in the environment abstraction)."
    if near:
        msg += f" Closest valid names: {', '.join(near)}."
    msg += f" {owner} has: {', '.join(valid) or '(nothing)'}"
    return "attribute_hallucination", msg, {"name": member, "owner": owner, "closest": near, "valid": valid}


def resolve_chain(abst: Any, chain: list[str | int]) -> tuple[str | None, int]:
    """Walk ``chain`` (attribute names; ``0`` for an index) from the root class.

    Returns ``(owner, i)``: the class that lacks ``chain[i]``, or ``(None, -1)`` when the
    chain resolves (or leaves the described classes, e.g. into an array).
    """
    cls: str | None = abst.root
    pending_list = False
    for i, part in enumerate(chain):
        if cls is None:
            return None, -1
        if part == 0:
            if not pending_list:
                return None, -1
            pending_list = False
            continue
        if pending_list:
            return None, -1
        c = abst.classes[cls]
        if part in c.methods:
            return None, -1
        if part not in c.attrs:
            return cls, i
        cls, pending_list = _class_type(c.attrs[part].type, abst.classes)
    return None, -1


def _self_chain(node: ast.AST) -> list[str | int] | None:
    """``self.a[0].b`` -> ['a', 0, 'b']; None if the chain is not rooted at ``self``."""
    parts: list[str | int] = []
    while True:
        if isinstance(node, ast.Attribute):
            parts.append(node.attr)
            node = node.value
        elif isinstance(node, ast.Subscript):
            parts.append(0)
            node = node.value
        else:
            break
    if isinstance(node, ast.Name) and node.id == "self":
        return parts[::-1]
    return None


def check_attributes(checked: CheckedCode | ast.Module, abst: Any, *, code: str | None = None) -> None:
    """Check every ``self.`` chain against the abstraction; raise the first mismatch.

    Attributes the code assigns on ``self`` itself (``self.prev = ...``) are its own state and allowed.
    """
    tree = checked.tree if isinstance(checked, CheckedCode) else checked
    own = checked.self_attrs if isinstance(checked, CheckedCode) else set()
    if abst is None:
        return
    seen: set[int] = set()
    nodes = sorted(
        (n for n in ast.walk(tree) if isinstance(n, ast.Attribute) and isinstance(n.ctx, ast.Load)),
        key=lambda n: (n.lineno, n.col_offset),
    )
    for node in nodes:
        if id(node) in seen:
            continue
        chain = _self_chain(node)
        if not chain:
            continue
        owner, i = resolve_chain(abst, chain)
        if owner is None:
            continue
        if i == 0 and chain[0] in own:
            continue
        expr = "self" + "".join(f".{p}" if isinstance(p, str) else "[...]" for p in chain[: i + 1])
        error_type, msg, details = describe_member_error(abst, owner, str(chain[i]), expr)
        raise _err(error_type, msg, node, **details)

"""Pull the reward program out of an LLM reply.

Handles fenced blocks (```python, ```py, ``` or ~~~), bare code, several
blocks (the one defining ``compute_dense_reward`` is kept, together with the
imports and helper functions/constants of the other blocks that it needs), and
prose without code (``no_code``).
"""

from __future__ import annotations

import ast
import re

from t2r_core.checks import REWARD_FN
from t2r_core.errors import RewardCodeError

__all__ = ["extract_code", "code_blocks"]

_FENCE = re.compile(
    r"^(?P<indent>[ \t]*)(?P<fence>`{3,}|~{3,})[ \t]*(?P<lang>[\w+.-]*)[^\n]*\n(?P<body>.*?)^(?P=indent)(?P=fence)[ \t]*$",
    re.MULTILINE | re.DOTALL,
)
_CODE_LANGS = {"", "python", "py", "python3", "py3"}
_DEF = re.compile(rf"^\s*def\s+{REWARD_FN}\s*\(", re.MULTILINE)
_CODE_START = re.compile(r"^(import |from \S+ import |def |class |@|[A-Za-z_]\w*\s*=)")


def code_blocks(reply: str) -> list[str]:
    """The fenced code blocks of ``reply`` that are (or may be) Python, in order."""
    out = []
    for m in _FENCE.finditer(reply.replace("\r\n", "\n")):
        if m.group("lang").lower() in _CODE_LANGS:
            body = m.group("body")
            indent = m.group("indent")
            if indent:
                body = "\n".join(line[len(indent) :] if line.startswith(indent) else line for line in body.splitlines())
            out.append(body.strip("\n") + "\n")
    return out


def _parses(code: str) -> bool:
    try:
        ast.parse(code)
        return True
    except SyntaxError:
        return False


def _bare_code(reply: str) -> str | None:
    """Code in a reply without fences: from the first code-looking line to the end of the function."""
    lines = reply.replace("\r\n", "\n").splitlines()
    if not any(_DEF.match(line) for line in lines):
        return None
    start = next(i for i, line in enumerate(lines) if _DEF.match(line))
    # include imports / helpers just above the function
    while start > 0 and (
        _CODE_START.match(lines[start - 1])
        or lines[start - 1].strip() == ""
        or lines[start - 1].startswith((" ", "\t", "#"))
    ):
        if (
            lines[start - 1].strip() == ""
            and start - 2 >= 0
            and not (_CODE_START.match(lines[start - 2]) or lines[start - 2].startswith((" ", "\t", "#")))
        ):
            break
        start -= 1
    # shrink from the end until it parses (trailing prose)
    for end in range(len(lines), start, -1):
        chunk = "\n".join(lines[start:end]).strip("\n") + "\n"
        if _DEF.search(chunk) and _parses(chunk):
            return chunk
    return "\n".join(lines[start:]).strip("\n") + "\n"  # let the checks report the syntax error


def _top_level_names(tree: ast.Module) -> dict[str, ast.stmt]:
    out: dict[str, ast.stmt] = {}
    for node in tree.body:
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
            out[node.name] = node
        elif isinstance(node, ast.Assign):
            for t in node.targets:
                if isinstance(t, ast.Name):
                    out[t.id] = node
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            out[node.target.id] = node
    return out


def _used_names(node: ast.AST) -> set[str]:
    return {n.id for n in ast.walk(node) if isinstance(n, ast.Name)} | {
        n.value.id for n in ast.walk(node) if isinstance(n, ast.Attribute) and isinstance(n.value, ast.Name)
    }


def _merge(main: str, others: list[str]) -> str:
    """``main`` plus the imports and definitions of ``others`` that it uses (transitively)."""
    try:
        main_tree = ast.parse(main)
    except SyntaxError:
        return main
    defined = set(_top_level_names(main_tree))
    imported = {
        (a.asname or a.name).split(".")[0]
        for n in main_tree.body
        if isinstance(n, ast.Import | ast.ImportFrom)
        for a in n.names
    }
    needed = _used_names(main_tree) - defined - imported
    extra_imports: list[str] = []
    extra_defs: list[str] = []
    seen_src: set[str] = set()
    for other in others:
        try:
            tree = ast.parse(other)
        except SyntaxError:
            continue
        names = _top_level_names(tree)
        changed = True
        while changed:
            changed = False
            for name in list(needed):
                node = names.get(name)
                if node is None:
                    continue
                src = ast.get_source_segment(other, node) or ""
                if src and src not in seen_src:
                    seen_src.add(src)
                    extra_defs.append(src)
                    needed |= _used_names(node) - defined - imported
                    changed = True
                needed.discard(name)
        for node in tree.body:
            if isinstance(node, ast.Import | ast.ImportFrom):
                bound = {(a.asname or a.name).split(".")[0] for a in node.names}
                if bound & needed or bound & {n for d in extra_defs for n in _used_names(ast.parse(d))}:
                    src = ast.get_source_segment(other, node) or ""
                    if src and src not in seen_src:
                        seen_src.add(src)
                        extra_imports.append(src)
    if not extra_imports and not extra_defs:
        return main
    parts = []
    if extra_imports:
        parts.append("\n".join(extra_imports))
    parts.append(main.strip("\n"))
    if extra_defs:
        parts.append("\n\n".join(extra_defs))
    return "\n\n".join(parts) + "\n"


def extract_code(reply: str) -> str:
    """The reward program in ``reply``; raises ``RewardCodeError('no_code')`` when there is none."""
    if not isinstance(reply, str) or not reply.strip():
        raise RewardCodeError(
            "no_code", "the reply is empty; it must contain a ```python block defining compute_dense_reward"
        )
    blocks = code_blocks(reply)
    if blocks:
        with_fn = [b for b in blocks if _DEF.search(b)]
        if with_fn:
            main = with_fn[-1]  # the last (usually final, corrected) version
            others = [b for b in blocks if b is not main]
            return _merge(main, others)
        if len(blocks) == 1 and _parses(blocks[0]):
            return blocks[0]  # a block without the function: the checks will say bad_signature
        joined = "\n\n".join(blocks)
        if _DEF.search(joined):
            return joined
        bare = _bare_code(reply)
        if bare:
            return bare
        return blocks[-1]
    bare = _bare_code(reply)
    if bare:
        return bare
    stripped = reply.strip()
    if _parses(stripped) and any(isinstance(n, ast.FunctionDef) for n in ast.parse(stripped).body):
        return stripped + "\n"
    raise RewardCodeError(
        "no_code",
        "the reply contains no Python code; answer with one ```python block that defines "
        "`def compute_dense_reward(self, action) -> float`",
    )

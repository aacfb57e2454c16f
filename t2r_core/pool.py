"""The few-shot pool's seed and the dependency-free ``lexical`` retriever.

``expert_examples()`` gathers every installed adapter's expert rewards.
``LexicalRetriever`` ranks them by TF-IDF cosine similarity of instructions;
it needs nothing beyond the standard library and is the fallback when no
embedding retriever (``chroma``) is installed.
"""

from __future__ import annotations

import json
import math
import re
from collections import Counter
from collections.abc import Sequence
from pathlib import Path

from t2r_core.protocols import RetrievedExample, RewardExample

__all__ = ["expert_examples", "LexicalRetriever", "tokenize"]

_WORD = re.compile(r"[a-z0-9]+")
_STOP = {"the", "a", "an", "to", "of", "in", "by", "its", "it", "and", "up", "while", "control"}


def tokenize(text: str) -> list[str]:
    return [w for w in _WORD.findall(text.lower()) if w not in _STOP]


def expert_examples(family: str | None = None) -> list[RewardExample]:
    """Expert rewards of every registered env family (the pool's seed)."""
    from t2r_core.plugins import get_registry

    reg = get_registry()
    out: list[RewardExample] = []
    for fam, abstraction in sorted(reg.envs.items()):
        if family is not None and fam != family:
            continue
        out.extend(abstraction.examples())
    return out


class LexicalRetriever:
    """TF-IDF over instructions; optionally persisted as JSON at ``path``."""

    name = "lexical"

    def __init__(self, path: str | Path | None = None, *, seed: bool = True) -> None:
        self.path = Path(path) / "lexical.json" if path else None
        self._entries: dict[str, RewardExample] = {}
        if self.path is not None and self.path.exists():
            for d in json.loads(self.path.read_text()):
                ex = RewardExample(**d)
                self._entries[ex.key] = ex
        if seed:
            for ex in expert_examples():
                self._entries.setdefault(ex.key, ex)

    def add(self, examples: Sequence[RewardExample]) -> int:
        for ex in examples:
            self._entries[ex.key] = ex
        self._save()
        return len(examples)

    def _save(self) -> None:
        if self.path is None:
            return
        self.path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.path.with_suffix(".tmp")
        tmp.write_text(json.dumps([e.to_dict() for e in self._entries.values()], indent=1))
        tmp.replace(self.path)

    def list(self, family: str | None = None) -> list[RewardExample]:
        return [e for e in self._entries.values() if family is None or e.family == family]

    def rebuild(self) -> int:
        """Re-seed from the installed adapters, keeping entries added from runs; return the entry count."""
        kept = {k: e for k, e in self._entries.items() if e.provenance != "expert"}
        self._entries = {ex.key: ex for ex in expert_examples()}
        self._entries.update(kept)
        self._save()
        return len(self._entries)

    def query(
        self,
        instruction: str,
        k: int = 1,
        *,
        family: str | None = None,
        exclude_task: str | None = None,
    ) -> list[RetrievedExample]:
        pool = [e for e in self.list(family) if e.task_id != exclude_task]
        if not pool or k <= 0:
            return []
        docs = [Counter(tokenize(e.instruction + " " + e.task_id.split("/")[-1].replace("-", " "))) for e in pool]
        df: Counter[str] = Counter()
        for d in docs:
            df.update(d.keys())
        n = len(docs)

        def vec(c: Counter[str]) -> dict[str, float]:
            return {w: tf * (math.log((1 + n) / (1 + df[w])) + 1.0) for w, tf in c.items()}

        q = vec(Counter(tokenize(instruction)))
        qn = math.sqrt(sum(v * v for v in q.values())) or 1.0
        scored = []
        for ex, d in zip(pool, docs):
            v = vec(d)
            vn = math.sqrt(sum(x * x for x in v.values())) or 1.0
            score = sum(q[w] * v.get(w, 0.0) for w in q) / (qn * vn)
            scored.append(RetrievedExample(ex, score))
        scored.sort(key=lambda r: (-r.score, r.example.task_id))
        return scored[:k]

"""The ``chroma`` retriever: a persistent, embedded Chroma store of reward examples.

Layout: one collection, ``t2r_pool``, in a ``chromadb.PersistentClient`` at
``retriever.path`` (default ``~/.cache/text2reward/pool``). Each entry's
document is its instruction (what is embedded and searched); its metadata
holds the reward code, task id, family, provenance, success rate, and
``t2r_seed`` (true for the expert rewards of installed adapters).

The collection's metadata records the embedding model and a content hash of
the seed. The store is seeded on first use and re-seeded whenever the
installed adapters' expert rewards change (the hash differs) or the store is
empty; entries added from runs are never touched by re-seeding. A change of
embedding model rebuilds the store (all entries are re-embedded).

chromadb, sentence-transformers and torch are imported on first use only.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import sqlite3
import threading
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

from t2r_core.protocols import RetrievedExample, RewardExample

__all__ = ["ChromaRetriever", "COLLECTION", "seed_hash"]

COLLECTION = "t2r_pool"
SCHEMA = 1
SeedSource = Callable[[], Sequence[RewardExample]] | Sequence[RewardExample] | None


def seed_hash(examples: Iterable[RewardExample]) -> str:
    """A content hash of seed examples (order-independent)."""
    rows = sorted(
        [e.key, e.instruction, e.code, e.task_id, e.family, e.provenance, e.success_rate] for e in examples
    )
    blob = json.dumps([SCHEMA, rows], sort_keys=True, default=str).encode()
    return hashlib.sha256(blob).hexdigest()[:32]


def _metadata(ex: RewardExample, *, seed: bool) -> dict[str, Any]:
    md: dict[str, Any] = {
        "key": ex.key,
        "task_id": ex.task_id,
        "family": ex.family,
        "provenance": ex.provenance,
        "code": ex.code,
        "t2r_seed": seed,
    }
    if ex.success_rate is not None:
        md["success_rate"] = float(ex.success_rate)
    return md


def _example(document: str | None, md: dict[str, Any]) -> RewardExample:
    sr = md.get("success_rate")
    return RewardExample(
        instruction=document or "",
        code=str(md.get("code", "")),
        task_id=str(md.get("task_id", "")),
        family=str(md.get("family", "")),
        provenance=str(md.get("provenance", "")),
        success_rate=None if sr is None else float(sr),
        id=str(md.get("key", "")),
    )


def _where(family: str | None, exclude_task: str | None, seed: bool | None = None) -> dict[str, Any] | None:
    conds: list[dict[str, Any]] = []
    if family is not None:
        conds.append({"family": family})
    if exclude_task is not None:
        conds.append({"task_id": {"$ne": exclude_task}})
    if seed is not None:
        conds.append({"t2r_seed": seed})
    if not conds:
        return None
    return conds[0] if len(conds) == 1 else {"$and": conds}


_UUID = re.compile(r"^[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}$")
_HNSW_FILES = {"data_level0.bin", "header.bin", "length.bin", "link_lists.bin", "index_metadata.pickle"}


def _remove_orphan_segments(path: Path) -> int:
    """Delete the HNSW segment folders of dropped collections.

    chromadb's local store keeps ``<path>/<segment-uuid>/`` after
    ``delete_collection`` (chroma-core/chroma#5520), so every rebuild would
    leak one. A folder is removed only when its name is a UUID, it holds
    nothing but HNSW index files, and no segment in ``chroma.sqlite3`` has
    that id.
    """
    db = path / "chroma.sqlite3"
    if not db.exists():
        return 0
    try:
        con = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
        try:
            live = {row[0] for row in con.execute("SELECT id FROM segments")}
        finally:
            con.close()
    except sqlite3.Error:
        return 0
    removed = 0
    for d in path.iterdir():
        if not d.is_dir() or not _UUID.match(d.name) or d.name in live:
            continue
        files = list(d.iterdir())
        if all(f.is_file() and f.name in _HNSW_FILES for f in files):
            shutil.rmtree(d, ignore_errors=True)
            removed += 1
    return removed


def _sort_key(e: RewardExample) -> tuple[str, str, str]:
    return (e.family, e.task_id, e.key)


class ChromaRetriever:
    """Few-shot pool in a persistent Chroma store, embedded with sentence-transformers.

    ``seed_examples`` replaces the default seed (every installed adapter's
    expert rewards, :func:`t2r_core.pool.expert_examples`): a sequence or a
    callable returning one; ``seed=False`` disables seeding.
    """

    name = "chroma"

    def __init__(
        self,
        path: str | os.PathLike[str] | None = None,
        *,
        embedding_model: str | None = None,
        k: int = 1,
        seed: bool = True,
        seed_examples: SeedSource = None,
    ) -> None:
        from t2r_chroma.embedding import model_spec

        if path is None:
            from t2r_core.config import default_pool_path

            path = default_pool_path()
        self.path = Path(path).expanduser()
        self.model = model_spec(embedding_model)
        self.k = k
        self._seed = seed
        self._seed_source = seed_examples
        self._client: Any = None
        self._coll: Any = None
        self._lock = threading.RLock()

    @classmethod
    def from_config(cls, config: Any) -> ChromaRetriever:
        """Build from a :class:`t2r_core.config.RetrieverConfig` (or ``None`` for defaults)."""
        if config is None:
            return cls()
        return cls(config.path, embedding_model=config.embedding_model, k=config.k)

    def __repr__(self) -> str:
        return f"ChromaRetriever(path={str(self.path)!r}, model={self.model!r})"

    # ------------------------------------------------------------------ store
    def _seed_examples(self) -> list[RewardExample]:
        src = self._seed_source
        if src is None:
            from t2r_core.pool import expert_examples

            return list(expert_examples())
        return list(src() if callable(src) else src)

    def _open_client(self) -> Any:
        if self._client is None:
            os.environ.setdefault("ANONYMIZED_TELEMETRY", "False")
            import chromadb
            from chromadb.config import Settings

            self.path.mkdir(parents=True, exist_ok=True)
            self._client = chromadb.PersistentClient(
                path=str(self.path), settings=Settings(anonymized_telemetry=False)
            )
        return self._client

    def _create(self, client: Any) -> Any:
        from t2r_chroma.ef import T2REmbeddingFunction

        return client.get_or_create_collection(
            COLLECTION,
            embedding_function=T2REmbeddingFunction(self.model),
            configuration={"hnsw": {"space": "cosine"}},
            metadata={"t2r_schema": SCHEMA, "t2r_embedding_model": self.model, "t2r_seed_hash": ""},
        )

    def _collection(self) -> Any:
        """The open collection, seeded and on the configured model."""
        with self._lock:
            if self._coll is not None:
                return self._coll
            client = self._open_client()
            coll = self._create(client)
            md = coll.metadata or {}
            if md.get("t2r_embedding_model") != self.model or md.get("t2r_schema") != SCHEMA:
                coll = self._recreate(client, coll)
            if self._seed:
                self._sync_seed(coll)
            self._coll = coll
            return coll

    def _retry(self, fn: Callable[[Any], Any]) -> Any:
        """Run ``fn(collection)``, reopening once if another handle rebuilt the store."""
        from chromadb.errors import NotFoundError

        try:
            return fn(self._collection())
        except NotFoundError:
            with self._lock:
                self._coll = None
            return fn(self._collection())

    def _entries(self, coll: Any, where: dict[str, Any] | None = None) -> list[tuple[RewardExample, bool]]:
        got = coll.get(where=where, include=["documents", "metadatas"])
        out = []
        for doc, md in zip(got["documents"] or [], got["metadatas"] or []):
            md = dict(md or {})
            out.append((_example(doc, md), bool(md.get("t2r_seed"))))
        return out

    @staticmethod
    def _upsert(coll: Any, examples: Sequence[RewardExample], *, seed: bool) -> int:
        by_key: dict[str, RewardExample] = {}
        for ex in examples:
            if not ex.family or not ex.task_id:
                raise ValueError(f"example {ex.key!r} needs a task_id and a family")
            by_key[ex.key] = ex
        if not by_key:
            return 0
        items = list(by_key.values())
        coll.upsert(
            ids=[e.key for e in items],
            documents=[e.instruction for e in items],
            metadatas=[_metadata(e, seed=seed) for e in items],
        )
        return len(items)

    def _set_meta(self, coll: Any, **values: Any) -> None:
        md = {"t2r_schema": SCHEMA, "t2r_embedding_model": self.model, "t2r_seed_hash": ""}
        md.update({k: v for k, v in (coll.metadata or {}).items() if k.startswith("t2r_")})
        md.update(values)
        coll.modify(metadata=md)

    def _sync_seed(self, coll: Any, *, force: bool = False) -> None:
        examples = self._seed_examples()
        h = seed_hash(examples)
        md = coll.metadata or {}
        if not force and md.get("t2r_seed_hash") == h and (coll.count() > 0 or not examples):
            return
        keys = {e.key for e in examples}
        old = coll.get(where={"t2r_seed": True}, include=[])["ids"]
        stale = [i for i in old if i not in keys]
        if stale:
            coll.delete(ids=stale)
        self._upsert(coll, examples, seed=True)
        self._set_meta(coll, t2r_seed_hash=h)

    def _recreate(self, client: Any, coll: Any | None) -> Any:
        """Drop and recreate the collection, re-embedding the entries kept.

        Entries added from runs are kept; seed entries too when this handle
        does not seed (``seed=False``), else the caller re-seeds.
        """
        from t2r_chroma.embedding import load_model

        load_model(self.model)  # fail (ConfigError) before anything is dropped
        rows = self._entries(coll) if coll is not None else []
        try:
            client.delete_collection(COLLECTION)
        except Exception:  # already gone (another handle rebuilt it)
            pass
        fresh = self._create(client)
        self._upsert(fresh, [ex for ex, is_seed in rows if not is_seed], seed=False)
        if not self._seed:
            self._upsert(fresh, [ex for ex, is_seed in rows if is_seed], seed=True)
        _remove_orphan_segments(self.path)
        return fresh

    # ------------------------------------------------------------------ API
    def add(self, examples: Sequence[RewardExample]) -> int:
        """Add or replace (by key) examples; return how many were written."""
        return self._retry(lambda c: self._upsert(c, list(examples), seed=False))

    def query(
        self,
        instruction: str,
        k: int | None = None,
        *,
        family: str | None = None,
        exclude_task: str | None = None,
    ) -> list[RetrievedExample]:
        """The ``k`` (default: the configured k, 1) entries nearest to ``instruction``, best first.

        ``family`` restricts the search to one env family (abstraction
        vocabularies differ); every entry of ``exclude_task`` is left out.
        """
        k = self.k if k is None else k
        if k <= 0:
            return []

        def run(coll: Any) -> list[RetrievedExample]:
            res = coll.query(
                query_texts=[instruction],
                n_results=k,
                where=_where(family, exclude_task),
                include=["documents", "metadatas", "distances"],
            )
            docs = (res.get("documents") or [[]])[0]
            mds = (res.get("metadatas") or [[]])[0]
            dists = (res.get("distances") or [[]])[0]
            out = [
                RetrievedExample(_example(doc, dict(md or {})), 1.0 - float(d)) for doc, md, d in zip(docs, mds, dists)
            ]
            out.sort(key=lambda r: (-round(r.score, 6), r.example.task_id, r.example.key))
            return out[:k]

        return self._retry(run)

    def list(self, family: str | None = None) -> list[RewardExample]:
        """Every entry (optionally of one family), sorted by family, task and key."""
        rows = self._retry(lambda c: self._entries(c, _where(family, None)))
        return sorted((ex for ex, _ in rows), key=_sort_key)

    def rebuild(self) -> int:
        """Re-embed everything from scratch: fresh seed + the kept run entries. Returns the entry count."""
        with self._lock:
            client = self._open_client()
            try:
                coll = self._create(client)
            except Exception:
                coll = None
            fresh = self._recreate(client, coll)
            if self._seed:
                self._sync_seed(fresh, force=True)
            self._coll = fresh
            return int(fresh.count())

    def count(self) -> int:
        """How many entries the store holds."""
        return int(self._retry(lambda c: c.count()))

    def info(self) -> dict[str, Any]:
        """Path, model, entry counts and seed hash (for ``t2r library list``)."""

        def run(coll: Any) -> dict[str, Any]:
            md = coll.metadata or {}
            return {
                "retriever": self.name,
                "path": str(self.path),
                "embedding_model": self.model,
                "entries": int(coll.count()),
                "seed_hash": md.get("t2r_seed_hash", ""),
            }

        return self._retry(run)

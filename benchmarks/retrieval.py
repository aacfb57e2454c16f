"""Few-shot pool: build time and warm query latency of the ``chroma`` retriever.

Builds a fresh store in a temp dir from every installed adapter's expert
rewards plus ``--synthetic`` generated entries, then times warm queries
(distinct instructions, family filter and own-task exclusion on, as the
prompt builder queries). Target: warm query <= 50 ms. Prints, never asserts.

    .venv/bin/python benchmarks/retrieval.py [--queries 200] [--synthetic 200]
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("ANONYMIZED_TELEMETRY", "False")
os.environ.setdefault("TOKENIZERS_PARALLELISM", "false")

VERBS = ["move", "push", "pull", "lift", "rotate", "open", "close", "press", "slide", "flip", "wave", "stack"]
OBJECTS = ["cube", "drawer", "door", "window", "button", "peg", "handle", "lever", "leg", "torso", "gripper", "ball"]
MANNER = ["quickly", "slowly", "to the left", "forward", "backward", "upwards", "by 0.2 meters", "while standing"]


def synthetic(n: int):
    from t2r_core.protocols import RewardExample

    out = []
    for i in range(n):
        v, o, m = VERBS[i % len(VERBS)], OBJECTS[(i // 3) % len(OBJECTS)], MANNER[(i // 7) % len(MANNER)]
        fam = ("bench-a", "bench-b")[i % 2]
        out.append(
            RewardExample(
                instruction=f"{v.capitalize()} the {o} {m}.",
                code=f"def compute_dense_reward(self, action) -> float:\n    return {i}.0\n",
                task_id=f"{fam}/task-{i}",
                family=fam,
            )
        )
    return out


def pct(xs: list[float], q: float) -> float:
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(round(q * (len(xs) - 1))))]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--queries", type=int, default=200)
    ap.add_argument("--synthetic", type=int, default=200)
    args = ap.parse_args()

    t0 = time.perf_counter()
    from t2r_core.pool import expert_examples

    experts = expert_examples()
    t_experts = time.perf_counter() - t0

    t0 = time.perf_counter()
    import chromadb  # noqa: F401
    from t2r_chroma.embedding import load_model
    from t2r_chroma.store import ChromaRetriever

    t_import = time.perf_counter() - t0

    t0 = time.perf_counter()
    load_model(None)
    t_model = time.perf_counter() - t0

    seed = experts + synthetic(args.synthetic)
    with tempfile.TemporaryDirectory() as tmp:
        r = ChromaRetriever(os.path.join(tmp, "pool"), seed_examples=seed)
        t0 = time.perf_counter()
        n = r.count()  # first use: create + embed + write the whole seed
        t_build = time.perf_counter() - t0

        t0 = time.perf_counter()
        ChromaRetriever(os.path.join(tmp, "pool"), seed_examples=seed).count()
        t_reopen = time.perf_counter() - t0

        t0 = time.perf_counter()
        r.rebuild()
        t_rebuild = time.perf_counter() - t0

        queries = [(e.instruction.replace(".", " carefully."), e.family, e.task_id) for e in seed]
        queries = (queries * (args.queries // max(1, len(queries)) + 1))[: args.queries]
        r.query(queries[0][0], family=queries[0][1])  # warm-up
        lat, cpu = [], []
        for text, fam, tid in queries:
            t0, c0 = time.perf_counter(), time.process_time()
            r.query(text, 1, family=fam, exclude_task=tid)
            lat.append((time.perf_counter() - t0) * 1000)
            cpu.append((time.process_time() - c0) * 1000)

        rep = []
        for text, fam, tid in queries[:50]:  # asked again: the query embedding is cached
            t0 = time.perf_counter()
            r.query(text, 1, family=fam, exclude_task=tid)
            rep.append((time.perf_counter() - t0) * 1000)

        from t2r_chroma.embedding import encode

        enc = []
        for text, _, _ in queries[:50]:
            t0 = time.perf_counter()
            encode([text])
            enc.append((time.perf_counter() - t0) * 1000)

    print(f"pool entries:                     {n} ({len(experts)} expert from adapters, {args.synthetic} synthetic)")
    print(f"collect adapters' expert rewards: {t_experts:.2f} s")
    print(f"import chromadb:                  {t_import:.2f} s")
    print(f"embedding model load (MiniLM):    {t_model:.2f} s  (torch + sentence-transformers import, once per process)")
    print(f"pool build (embed + write):       {t_build:.2f} s  ({t_build / max(1, n) * 1000:.1f} ms/entry)")
    print(f"reopen existing store (no-op):    {t_reopen * 1000:.0f} ms")
    print(f"rebuild:                          {t_rebuild:.2f} s")
    print(
        f"warm query (k=1, family, exclude): median {statistics.median(lat):.1f} ms, "
        f"p95 {pct(lat, 0.95):.1f} ms, max {max(lat):.1f} ms over {len(lat)}  (target <= 50 ms)"
    )
    print(f"  CPU time per warm query:        median {statistics.median(cpu):.1f} ms (all threads; waiting for a core not counted)")
    print(f"  load average at the end:        {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    print(f"query embedding alone (uncached): median {statistics.median(enc):.1f} ms")
    print(f"repeated query (cached embedding): median {statistics.median(rep):.1f} ms, p95 {pct(rep, 0.95):.1f} ms")


if __name__ == "__main__":
    main()

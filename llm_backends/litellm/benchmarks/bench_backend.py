"""Measure the litellm backend's overhead against a local fake provider (prints, never asserts).

    .venv/bin/python llm_backends/litellm/benchmarks/bench_backend.py [--calls 50]

Figures: first call (includes importing litellm), steady-state latency of
``complete()`` vs. a raw urllib POST to the same server, n=4 in one request
vs. four requests (ollama route), and the retry path (500 then 200).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
import urllib.request

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
os.environ.setdefault("LITELLM_OFFLINE_MODE", "true")

from t2r_litellm.backend import LiteLLMBackend  # noqa: E402
from t2r_litellm.testing import FakeProvider, Step  # noqa: E402

from t2r_core.config import LLMConfig  # noqa: E402

MESSAGES = [{"role": "system", "content": "You write reward code."}, {"role": "user", "content": "Stand up."}]


def _ms(xs: list[float]) -> str:
    return f"median {statistics.median(xs) * 1e3:.2f} ms, p90 {sorted(xs)[int(0.9 * (len(xs) - 1))] * 1e3:.2f} ms"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--calls", type=int, default=50)
    args = ap.parse_args()
    with FakeProvider() as p:
        b = LiteLLMBackend(LLMConfig(model="openai/test-model", api_base=p.url + "/v1"))
        t0 = time.perf_counter()
        b.complete(MESSAGES)
        print(f"first call (imports litellm): {(time.perf_counter() - t0) * 1e3:.0f} ms")

        lat = []
        for _ in range(args.calls):
            t0 = time.perf_counter()
            b.complete(MESSAGES)
            lat.append(time.perf_counter() - t0)
        print(f"complete(), openai/ route, n=1, {args.calls} calls: {_ms(lat)}")

        raw = []
        body = json.dumps({"model": "test-model", "messages": MESSAGES}).encode()
        for _ in range(args.calls):
            req = urllib.request.Request(p.url + "/v1/chat/completions", data=body, headers={"Content-Type": "application/json"})
            t0 = time.perf_counter()
            with urllib.request.urlopen(req) as r:
                r.read()
            raw.append(time.perf_counter() - t0)
        print(f"raw urllib POST to the same server:           {_ms(raw)}")
        print(f"backend overhead (median): {(statistics.median(lat) - statistics.median(raw)) * 1e3:.2f} ms per call")

        lat4 = []
        for _ in range(max(5, args.calls // 5)):
            t0 = time.perf_counter()
            b.complete(MESSAGES, n=4)
            lat4.append(time.perf_counter() - t0)
        print(f"openai/ route n=4 (one request):  {_ms(lat4)}")

        o = LiteLLMBackend(LLMConfig(model="ollama_chat/codellama", api_base=p.url))
        o.complete(MESSAGES)
        lato = []
        for _ in range(max(5, args.calls // 5)):
            t0 = time.perf_counter()
            o.complete(MESSAGES, n=4)
            lato.append(time.perf_counter() - t0)
        print(f"ollama_chat/ route n=4 (four requests): {_ms(lato)}")

        r = LiteLLMBackend(LLMConfig(model="openai/test-model", api_base=p.url + "/v1"), backoff_base=0.05)
        p.push(Step(status=500), Step(replies=["ok"]))
        t0 = time.perf_counter()
        r.complete(MESSAGES)
        print(f"500 then 200 with 0.05 s backoff: {(time.perf_counter() - t0) * 1e3:.0f} ms, retries={r.last_call.retries}")
        print("usage totals:", b.usage_totals())


if __name__ == "__main__":
    main()

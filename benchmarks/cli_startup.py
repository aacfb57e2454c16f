"""Wall time of `t2r plugins list` against `python -c pass`, measured in the same run.

Prints median seconds of each and the difference; the target is `t2r plugins
list` under 1 s on this machine with every plugin of the repo installed.

    .venv/bin/python benchmarks/cli_startup.py [--repeat 7]
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import time


def timed(cmd: list[str], repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()
    t2r = shutil.which("t2r", path=os.path.dirname(sys.executable)) or "t2r"
    base = timed([sys.executable, "-c", "pass"], args.repeat)
    listing = timed([t2r, "plugins", "list", "--json"], args.repeat)
    n = subprocess.run([t2r, "plugins", "list", "--json"], capture_output=True, text=True).stdout.count('"name"')
    print(f"plugins installed:            {n}")
    print(f"python -c pass (median):      {base:.3f} s")
    print(f"t2r plugins list (median):    {listing:.3f} s")
    print(f"ratio t2r / python:           {listing / base:.1f}x")
    print(f"t2r overhead over python:     {listing - base:.3f} s")
    print(f"target < 1 s:                 {'met' if listing < 1.0 else 'NOT met'}")


if __name__ == "__main__":
    main()

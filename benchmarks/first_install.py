"""A newcomer's first install, timed: the compiled kernels are paid for once.

A fresh clone of this repository's HEAD in a temporary folder, with an empty user cache
(``XDG_CACHE_HOME`` pointed into it), then the README's steps to the letter:

1. set-up 1: ``python3 -m venv .venv && .venv/bin/pip install . && .venv/bin/vsctl demo``
2. set-up 2: ``python3 -m venv .venv && .venv/bin/pip install -e '.[test]' &&
   .venv/bin/python -m pytest`` (``--tests`` runs part of the suite instead of all of it: the
   whole suite takes minutes, and a shared machine should not run it for a benchmark)
3. ``.venv/bin/vsctl info firmware_logs/sim-circle-sosm-friction.mcap``

Each step's seconds are printed, and whether it compiled the kernels: a step compiled when a
new key folder of the cache was marked complete during it (the first command's
``vsctl: compiling vsctl's kernels, once`` line; the marker records how long it took).

    python benchmarks/first_install.py [--tests 'tests/test_jit.py']
"""

from __future__ import annotations

import argparse
import os
import subprocess
import tempfile
import time
from pathlib import Path

from trees import ROOT


def markers(cache: Path) -> dict[str, str]:
    """Key folder → what its marker says (the seconds its compile took)."""
    base = cache / "vsctl" / "numba"
    return {p.parent.name: p.read_text("utf-8").strip() for p in base.glob("*/complete")}


def step(name: str, script: str, clone: Path, env: dict[str, str], cache: Path
         ) -> tuple[str, float, str, str]:
    before = markers(cache)
    start = time.perf_counter()
    done = subprocess.run(["bash", "-c", script], cwd=clone, env=env, capture_output=True,
                          text=True, check=False)
    seconds = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"{name}: exit {done.returncode}\n{done.stdout[-3000:]}\n"
                         f"{done.stderr[-3000:]}")
    new = {k: v for k, v in markers(cache).items() if k not in before}
    compiled = ", ".join(f"compiled ({v})" for v in new.values()) or "loaded, no compile"
    said = [ln for ln in done.stderr.splitlines() if ln.startswith("vsctl: compil")]
    return name, seconds, compiled, "; ".join(said)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tests", default="", help="what set-up 2's pytest runs (default: all, "
                                                "as the README says)")
    args = ap.parse_args()
    head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                          text=True, check=True).stdout.strip()
    with tempfile.TemporaryDirectory(prefix="vsctl-first-install-") as tmp:
        clone, cache = Path(tmp) / "vsctl", Path(tmp) / "cache"
        subprocess.run(["git", "clone", "--quiet", str(ROOT), str(clone)], check=True)
        env = {k: v for k, v in os.environ.items()
               if not k.startswith(("NUMBA_", "VIRTUAL_ENV", "PYTHON"))}
        env["XDG_CACHE_HOME"] = str(cache)
        env["PATH"] = os.pathsep.join(p for p in env.get("PATH", "").split(os.pathsep)
                                      if ".venv" not in p)
        tests = f" {args.tests}" if args.tests else ""
        rows = [
            step("set-up 1: venv + pip install .", "python3 -m venv .venv && .venv/bin/pip "
                 "install -q .", clone, env, cache),
            step("set-up 1: vsctl demo", ".venv/bin/vsctl demo", clone, env, cache),
            step("set-up 2: venv + pip install -e '.[test]'", "python3 -m venv .venv && "
                 ".venv/bin/pip install -q -e '.[test]'", clone, env, cache),
            step(f"set-up 2: pytest{tests or ' (all)'}",
                 f".venv/bin/python -m pytest -q -p no:cacheprovider{tests}", clone, env, cache),
            step("vsctl info (a firmware log)", ".venv/bin/vsctl info "
                 "firmware_logs/sim-circle-sosm-friction.mcap", clone, env, cache),
        ]
    load = os.getloadavg()
    print(f"fresh clone of {head}, empty cache (load {load[0]:.1f}/{load[1]:.1f}/{load[2]:.1f})")
    for name, seconds, compiled, said in rows:
        print(f"  {name:<44} {seconds:7.1f} s  {compiled}" + (f"  [{said}]" if said else ""))
    paid = sum("compiled (" in r[2] for r in rows)
    print(f"steps that compiled the kernels: {paid} (goal: 1)")


if __name__ == "__main__":
    main()

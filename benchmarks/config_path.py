"""The path of a command's configuration through the code: which of vsctl's modules a
``vsctl simulate`` hands its configuration to, and how often it comes back up.

Runs ``vsctl simulate`` in this process (a short visual-servo trial, written to a temporary
directory) under :func:`sys.setprofile` and watches every call of a Python function defined in
vsctl. A call *carries the configuration* when one of its arguments (or an item of a tuple,
list or dict argument) is an instance of a class defined in ``vsctl.config.schema`` or
``vsctl.config.plant`` — the ``RigConfig``, one of its sections (``config.robot``,
``config.friction``, ...) or the ``Rig`` of a plant and its firmware. Printed:

* **modules entered** — the modules (and their top-level units) with a function that was
  called with the configuration;
* **hand-overs** — call sites (file:line) at which a function of one module hands the
  configuration to a function of another;
* **comes back up** — how often a function, having handed the configuration down to another
  module and got the answer back, hands it down again (per function call: the hand-overs it
  makes beyond the first, summed). A command that turns the configuration into its parameters
  once, at its edge, has few; one whose every layer reads the configuration's shape again has
  many;
* **into a lower layer / within a unit / into the same or a higher layer** — each hand-over's
  direction by the layers of ``benchmarks/import_graph.py`` (a hand-over upwards is a call
  back: a function of a lower layer calling one it was given).

    python benchmarks/config_path.py [--src DIR] [--duration S]

``--src DIR``: measure the vsctl under DIR (e.g. another revision, ``git archive REV vsctl |
tar -x -C DIR``) instead of the installed one; the layers are that tree's.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from collections import Counter, defaultdict
from pathlib import Path
from types import FrameType
from typing import Any

HERE = Path(__file__).resolve().parent
CONFIG_MODULES = ("vsctl.config.schema", "vsctl.config.plant")


def _carries(value: Any) -> bool:
    if type(value).__module__ in CONFIG_MODULES:
        return True
    if isinstance(value, tuple | list):
        return any(type(v).__module__ in CONFIG_MODULES for v in value[:16])
    if isinstance(value, dict):
        return any(type(v).__module__ in CONFIG_MODULES for v in list(value.values())[:16])
    return False


def _arguments(frame: FrameType) -> list[Any]:
    code = frame.f_code
    n = code.co_argcount + code.co_kwonlyargcount
    n += bool(code.co_flags & 0x04) + bool(code.co_flags & 0x08)  # *args, **kwargs
    loc = frame.f_locals
    return [loc[name] for name in code.co_varnames[:n] if name in loc]


class Watcher:
    """The profile hook: the configuration's calls between vsctl's modules."""

    def __init__(self, root: Path) -> None:
        self.root = str(root) + "/"
        self.entered: Counter[str] = Counter()
        self.handovers: Counter[tuple[str, int, str, str]] = Counter()
        self.per_frame: dict[FrameType, int] = defaultdict(int)  # frames kept: ids not reused
        self.modules: dict[str, str | None] = {}
        self.started: set[FrameType] = set()  # generator frames (kept alive: ids not reused)

    def module(self, filename: str) -> str | None:
        if filename not in self.modules:
            name = None
            if filename.startswith(self.root) and filename.endswith(".py"):
                parts = filename[len(self.root):-3].split("/")
                if parts[-1] == "__init__":
                    parts.pop()
                name = ".".join(parts)
            self.modules[filename] = name
        return self.modules[filename]

    def __call__(self, frame: FrameType, event: str, arg: Any) -> None:
        if event != "call":
            return
        if frame.f_code.co_flags & 0x2A0:  # a generator or coroutine: resumed, or started
            if frame in self.started:
                return
            self.started.add(frame)
        mod = self.module(frame.f_code.co_filename)
        if mod is None or mod.startswith("vsctl.config"):
            return  # the configuration's own package builds and checks it
        try:
            args = _arguments(frame)
        except Exception:  # a frame whose locals cannot be read: not the configuration's
            return
        if not any(_carries(a) for a in args):
            return
        self.entered[mod] += 1
        caller = frame.f_back
        while caller is not None and self.module(caller.f_code.co_filename) is None:
            caller = caller.f_back  # through click's and the standard library's frames
        if caller is None:
            return
        cmod = self.module(caller.f_code.co_filename)
        if cmod is not None and cmod != mod:
            self.handovers[(cmod, caller.f_lineno, mod, frame.f_code.co_name)] += 1
            self.per_frame[caller] += 1


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--src", type=Path, help="the directory holding the vsctl/ to measure")
    ap.add_argument("--duration", type=float, default=3.0, help="trial length, s (default 3)")
    args = ap.parse_args()
    if args.src is not None:
        sys.path.insert(0, str(args.src.resolve()))
    sys.path.insert(0, str(HERE))
    import import_graph

    import vsctl
    from vsctl.cli.main import cli

    src = Path(vsctl.__file__).resolve().parent.parent
    an = import_graph.analyse(import_graph.read_graph(src))
    watcher = Watcher(src)
    with tempfile.TemporaryDirectory() as tmp:
        argv = ["simulate", "--duration", str(args.duration), "-o", f"{tmp}/trial.mcap"]
        # warm: numba's kernels compiled or loaded, every module imported, before watching
        cli.main(argv, standalone_mode=False)
        watcher = Watcher(src)
        sys.setprofile(watcher)
        try:
            cli.main([*argv, "--force"], standalone_mode=False)
        finally:
            sys.setprofile(None)

    def layer(mod: str) -> int:
        return an.layers.get(".".join(mod.split(".")[:2]), -1)

    units = sorted({".".join(m.split(".")[:2]) for m in watcher.entered})
    def unit(mod: str) -> str:
        return ".".join(mod.split(".")[:2])

    down = sum(1 for (c, _, m, _) in watcher.handovers if layer(m) < layer(c))
    same = sum(1 for (c, _, m, _) in watcher.handovers if unit(m) == unit(c))
    up = len(watcher.handovers) - down - same
    back_up = sum(n - 1 for n in watcher.per_frame.values() if n > 1)
    print(f"vsctl simulate --duration {args.duration:g} ({src}):")
    print(f"  modules entered with the configuration: {len(watcher.entered)} "
          f"(in {len(units)} units: {', '.join(u.removeprefix('vsctl.') for u in units)})")
    print(f"  hand-overs between modules (call sites): {len(watcher.handovers)} "
          f"({down} into a lower layer, {same} within a unit, {up} into the same or a higher "
          "layer)")
    print(f"  comes back up (hand-overs after the first from one function call): {back_up}")
    print("  modules entered (calls):")
    for mod, n in sorted(watcher.entered.items()):
        print(f"    {mod} ({n}), layer {layer(mod)}")
    print("  hand-overs (caller:line -> callee, calls):")
    for (c, line, m, fn), n in sorted(watcher.handovers.items()):
        print(f"    {c}:{line} -> {m}.{fn} ({n})")
    return 0


if __name__ == "__main__":
    sys.exit(main())

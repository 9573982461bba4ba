"""What the two-process demo's parent pays for the friction branch's logs: reading them back
from the files (what it does, while the branch identifies) against receiving the branch's kept
logs through the fork's pipe (pickled by the branch, on its path, unpickled here).

The friction sweep and the pre-sliding ramps of the shipped configuration are simulated once
(the demo's own experiments; its lab's drawn plant makes no difference to the sizes), kept in
memory as the branch keeps them; then, best of 3 each: ``read_log(path, FRICTION_TOPICS)`` of
both files; ``pickle.dumps`` / ``pickle.loads`` of both kept logs; a forked branch
(:class:`vsctl.processes.Forked`) handing both kept logs back, from its start to this process
holding them; and the friction identification on them (what the parent's reading overlaps).
"""

from __future__ import annotations

import pickle
import tempfile
import time
from pathlib import Path

from vsctl.analysis.friction import identify
from vsctl.config import load_config
from vsctl.demo import FRICTION_TOPICS
from vsctl.logio.reader import read_log
from vsctl.processes import Forked
from vsctl.sim.trial import simulate_to_file


def best(fn: object, repeats: int = 3) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()  # type: ignore[operator]
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> None:
    config = load_config()
    with tempfile.TemporaryDirectory() as tmp:
        paths = [Path(tmp) / "friction-sweep.mcap", Path(tmp) / "presliding.mcap"]
        kept = [simulate_to_file(config, path, experiment=experiment, keep=FRICTION_TOPICS).log
                for path, experiment in zip(paths, ("friction-sweep", "presliding"),
                                            strict=True)]
        read_s = best(lambda: [read_log(p, topics=FRICTION_TOPICS) for p in paths])
        blobs: list[bytes] = []
        dumps_s = best(lambda: blobs.__setitem__(slice(None), [
            pickle.dumps(log, protocol=pickle.HIGHEST_PROTOCOL) for log in kept]))
        loads_s = best(lambda: [pickle.loads(b) for b in blobs])

        def handed_back() -> None:
            branch = Forked("friction logs", lambda channel: kept)
            try:
                branch.result()
            finally:
                branch.stop()

        branch_s = best(handed_back)
        identify_s = best(lambda: identify(kept))
        size = sum(p.stat().st_size for p in paths)
    mb = sum(len(b) for b in blobs) / 1e6
    print(f"the friction branch's two logs ({size / 1e6:.1f} MB of files), best of 3:")
    print(f"  read back by the parent (read_log, {len(FRICTION_TOPICS)} topics)  "
          f"{read_s:.3f} s, in the parent, while the branch identifies")
    print(f"  through the pipe: pickled by the branch {dumps_s:.3f} s (on its path), "
          f"{mb:.1f} MB through the pipe, unpickled by the parent {loads_s:.3f} s")
    print(f"  a forked branch handing both back, fork to held: {branch_s:.3f} s")
    print(f"  the friction identification on them (what the reading overlaps) {identify_s:.3f} s")


if __name__ == "__main__":
    main()

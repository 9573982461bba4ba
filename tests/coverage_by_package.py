"""Branch coverage of vsctl per package, from a coverage.py data file (docs/testing.md).

    .venv/bin/python benchmarks/coverage_report.py     # runs the shards, combines, calls this
    .venv/bin/python tests/coverage_by_package.py /tmp/vsctl-coverage/.coverage [--missing PKG ...]

Prints a table of statements and branches covered per package (``vsctl/<package>/`` or a
top-level module), the line-and-branch figure coverage.py reports, and with ``--missing`` the
partial branches (line → destination not taken) of the packages named. Not a test module."""

from __future__ import annotations

import argparse
import json
import tempfile
from collections import defaultdict
from pathlib import Path

import coverage

CONFIG = Path(__file__).with_name("coverage.ini")


def package_of(path: str) -> str:
    parts = Path(path).parts
    i = len(parts) - 1 - parts[::-1].index("vsctl")
    rest = parts[i + 1:]
    return f"{rest[0]}/" if len(rest) > 1 else rest[0]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("data_file")
    ap.add_argument("--missing", nargs="*", default=[], metavar="PKG",
                    help="list the branches not taken in these packages (e.g. control/ "
                         "record.py)")
    args = ap.parse_args()
    cov = coverage.Coverage(data_file=args.data_file, config_file=str(CONFIG))
    cov.load()
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "cov.json"
        cov.json_report(outfile=str(out))
        files = json.loads(out.read_text())["files"]
    sums: dict[str, list[int]] = defaultdict(lambda: [0, 0, 0, 0])
    missing: dict[str, list[str]] = defaultdict(list)
    for path, f in files.items():
        pkg = package_of(path)
        s = f["summary"]
        for k, key in enumerate(("num_statements", "covered_lines", "num_branches",
                                 "covered_branches")):
            sums[pkg][k] += int(s[key])
        if pkg in args.missing:
            short = path[path.rindex("vsctl/"):]
            for a, b in f.get("missing_branches", []):
                missing[pkg].append(f"{short}:{a} → {'exit' if b < 0 else b}")
    print("| package | statements | covered | branches | covered | branch coverage | "
          "line + branch |")
    print("|---|---|---|---|---|---|---|")
    total = [0, 0, 0, 0]
    for pkg in sorted(sums):
        n, c, nb, cb = sums[pkg]
        total = [t + x for t, x in zip(total, sums[pkg], strict=True)]
        print(f"| `{pkg}` | {n} | {c} | {nb} | {cb} | {100 * cb / max(nb, 1):.1f} % | "
              f"{100 * (c + cb) / max(n + nb, 1):.1f} % |")
    n, c, nb, cb = total
    print(f"| **vsctl** | {n} | {c} | {nb} | {cb} | {100 * cb / max(nb, 1):.1f} % | "
          f"{100 * (c + cb) / max(n + nb, 1):.1f} % |")
    for pkg in args.missing:
        print(f"\n{pkg}: {len(missing[pkg])} branches not taken")
        for line in missing[pkg]:
            print(f"  {line}")


if __name__ == "__main__":
    main()

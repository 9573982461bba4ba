"""How vsctl/'s Python grew or shrank between two commits, new features counted apart.

    python benchmarks/line_count.py [--base REV] [--head REV] [--units]

Every file under vsctl/ is cut into top-level units — each function and class (decorators
included) and the module's rest (imports, constants, docstring, blank lines) — named
``module:unit``. A unit of the head is *kept* when the base has it under the same name,
*moved* when the base has one unit of its name in another module (or in the module git
sees renamed), else *new*; a unit of the base that is none of these is *gone*.

New units are then sorted by :data:`FEATURES`: the capabilities that did not exist at
``--base`` (the default is main when the one-stream work was asked for), each with the units
that are it. A new unit no feature claims counts as the existing code's: it is what a
restructuring wrote in place of what it removed. So "existing code" at the head is every
line but the features' units; growth of a kept unit is counted as existing code too, even
where a feature was added inside it (the count leans against a shrink, not for one).
"""

from __future__ import annotations

import argparse
import ast
import fnmatch
import subprocess
import sys
from collections import defaultdict

BASE = "2015fe5"  # main when the one-stream work was asked for

# feature -> patterns of ``module:unit`` (fnmatch) that are the feature's own new units
FEATURES: dict[str, tuple[str, ...]] = {
    "the rig's twin: calibrate-rig, validate-twin, plant files, the firmware's task camera": (
        "vsctl.calibration.*:*", "vsctl.config.plant:*", "vsctl.cli.calibrate_rig:*",
        "vsctl.cli.validate_twin:*", "vsctl.cli.render_twin:*",
        "vsctl.cli.render_calibration:*", "vsctl.report.twin_page:*",
        "vsctl.report.__init__:_twin", "vsctl.demo:_twin", "vsctl.demo:Lab",
        "vsctl.demo:TwinBranch", "vsctl.demo:_Window", "vsctl.demo:_window",
        "vsctl.demo:verdict_line", "vsctl.demo:_verdict", "vsctl.demo:_change",
        "vsctl.demo:_mrad", "vsctl.demo:friction_beside", "vsctl.demo:_sigma1",
        "vsctl.replay:closed_loop_rig",
        "vsctl.config.schema:TaskCamera", "vsctl.config.schema:key_role",
        "vsctl.config.schema:plant_keys", "vsctl.analysis.friction.identify:_configured_sigma0",
    ),
    "the bristle experiment and its σ1 fit": (
        "vsctl.analysis.friction.bristle:*", "vsctl.report.bristle_data:*",
        "vsctl.report.bristle_page:*", "vsctl.control.experiments:bristle_*",
        "vsctl.control.experiments:Bristle*", "vsctl.control.trial:BristleSines",
        "vsctl.config.schema:Bristle", "vsctl.analysis.friction.logdata:listed_bristle",
    ),
    "σ0 as a bound when pre-sliding creeps": (
        "vsctl.analysis.friction.presliding:unresolved",
    ),
    "the joint speed stop and the planned-move check": (
        "vsctl.sim.rig:joint_speed_event", "vsctl.control.experiments:moves_to",
    ),
    "one configure contract for both daemons (JSON Schema)": ("vsctl.riglink.contract:*",),
    "the Python API": ("vsctl.api:*",),
    "the rig clock placed by the whole trial's arrivals (record, recover)": (
        "vsctl.logio.clock:*",
    ),
    "inputs opened as regular files only (no FIFO hangs)": ("vsctl.inputs:*",),
    "the report's new figures (reversals, friction compensation, phase portrait, θ̂ "
    "references, overlays, rejected plateaus)": (
        "vsctl.report.servo_pages:reversals", "vsctl.report.servo_pages:friction_compensation",
        "vsctl.report.servo_pages:sliding_variables", "vsctl.report.servo_pages:_envelope",
        "vsctl.report.servo_pages:_stack", "vsctl.report.servo_pages:_difference",
        "vsctl.report.data:theta_reference", "vsctl.report.data:ThetaReference",
        "vsctl.report.data:truth_friction", "vsctl.report.data:model_friction",
        "vsctl.report.data:FrictionCompare", "vsctl.report.data:_lugre_friction",
        "vsctl.report.data:phase_portrait", "vsctl.report.data:PhasePortrait",
        "vsctl.report.friction_data:left_out", "vsctl.report.friction_data:rejections",
        "vsctl.report.friction_data:static_parameters", "vsctl.report.__init__:_friction_models",
        "vsctl.report.summary:definitions", "vsctl.report.summary:_reversal_count",
        "vsctl.analysis.tracking:trajectory_reversals",
        "vsctl.analysis.tracking:desired_joint_path",
    ),
    "help and did-you-mean on the command line": (
        "vsctl.cli.main:help_command", "vsctl.cli.main:did_you_mean",
        "vsctl.config.fields:did_you_mean",
    ),
}


def git(*args: str) -> str:
    return subprocess.run(["git", *args], capture_output=True, text=True, check=True).stdout


def units_at(rev: str) -> dict[str, int]:
    """``module:unit`` → its lines, for every Python file under vsctl/ at ``rev``."""
    units: dict[str, int] = {}
    for path in git("ls-tree", "-r", "--name-only", rev, "vsctl/").split():
        if not path.endswith(".py"):
            continue
        text = git("show", f"{rev}:{path}")
        module = path[:-3].replace("/", ".")
        used = 0
        for node in ast.parse(text).body:
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                start = min([node.lineno, *(d.lineno for d in node.decorator_list)])
                assert node.end_lineno is not None
                units[f"{module}:{node.name}"] = node.end_lineno - start + 1
                used += units[f"{module}:{node.name}"]
        units[f"{module}:<module>"] = len(text.splitlines()) - used
    return units


def renamed_modules(base: str, head: str) -> dict[str, str]:
    """head module → base module, for the files git sees renamed."""
    pairs = {}
    for line in git("diff", "-M", "--name-status", base, head, "--", "vsctl/").splitlines():
        status, *paths = line.split("\t")
        if status.startswith("R") and paths[0].endswith(".py"):
            old, new = (p[:-3].replace("/", ".") for p in paths)
            pairs[new] = old
    return pairs


def feature_of(unit: str) -> str | None:
    for feature, patterns in FEATURES.items():
        if any(fnmatch.fnmatchcase(unit, p) for p in patterns):
            return feature
    return None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", default=BASE)
    parser.add_argument("--head", default="HEAD")
    parser.add_argument("--units", action="store_true", help="list every new and gone unit")
    args = parser.parse_args()
    base, head = units_at(args.base), units_at(args.head)
    renamed = renamed_modules(args.base, args.head)
    names_base: dict[str, list[str]] = defaultdict(list)
    for unit in base:
        names_base[unit.split(":")[1]].append(unit)

    origin: dict[str, str] = {}  # head unit → the base unit it is
    for unit in head:
        module, name = unit.split(":")
        if unit in base:
            origin[unit] = unit
        elif f"{renamed.get(module)}:{name}" in base:
            origin[unit] = f"{renamed[module]}:{name}"
        elif name != "<module>" and len(names_base[name]) == 1 and names_base[name][0] not in head:
            origin[unit] = names_base[name][0]
    new = [u for u in head if u not in origin]
    gone = [u for u in base if u not in set(origin.values())]
    by_feature: dict[str, int] = defaultdict(int)
    for unit in new:
        by_feature[feature_of(unit) or ""] += head[unit]
    unclaimed = [pattern for patterns in FEATURES.values() for pattern in patterns
                 if not any(fnmatch.fnmatchcase(u, pattern) for u in new)]
    if unclaimed:
        sys.exit(f"line_count: patterns that match no new unit: {', '.join(unclaimed)}")

    kept_base = sum(base[origin[u]] for u in origin)
    kept_head = sum(head[u] for u in origin)
    features = sum(v for k, v in by_feature.items() if k)
    print(f"vsctl/ Python lines: {sum(base.values())} at {args.base}, "
          f"{sum(head.values())} at {args.head}")
    print(f"  units kept or moved: {kept_base} -> {kept_head} ({kept_head - kept_base:+d})")
    print(f"  units gone: -{sum(base[u] for u in gone)}")
    print(f"  new units written in place of what went: +{by_feature['']}")
    print(f"  new features' units: +{features}")
    for feature, lines in sorted(by_feature.items(), key=lambda kv: -kv[1]):
        if feature:
            print(f"    {lines:6d}  {feature}")
    existing = sum(head.values()) - features
    print(f"existing code: {sum(base.values())} -> {existing} "
          f"({existing - sum(base.values()):+d}, {existing / sum(base.values()) - 1:+.1%})")
    if args.units:
        for unit in sorted(new, key=lambda u: -head[u]):
            print(f"new  {head[unit]:5d}  {unit}  [{feature_of(unit) or 'existing'}]")
        for unit in sorted(gone, key=lambda u: -base[u]):
            print(f"gone {base[unit]:5d}  {unit}")


if __name__ == "__main__":
    main()

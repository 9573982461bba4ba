"""The ``[friction]`` TOML fragment written by ``vsctl identify-friction -o`` (docs/friction.md).

Keys are the identified values (and the assumed ones with ``--fill-assumed``); bounds and open
parameters are comments, and a pair with one joint open carries the log's configured value for
it, marked. Before it is returned the fragment must make a valid configuration merged over the
log's configuration and over the reference rig, and a passive one (σ2 > σ1 (Fs − Fc)/Fc) over
the log's, unless ``allow_nonpassive``.
"""

from __future__ import annotations

import textwrap
import tomllib
from typing import Any

from vsctl.analysis.friction.result import ASSUMED, BOUND, IDENTIFIED, FrictionResult, JointFit
from vsctl.config.load import config_from_table, default_table, merge
from vsctl.config.params import lugre_params_from_config
from vsctl.errors import AnalysisError, ConfigError
from vsctl.logio.reader import TrialLog
from vsctl.models.lugre import passivity_warning

KEYS = ("fc", "sigma2", "fs", "vs", "sigma0", "sigma1")
PASSIVITY_KEYS = ("sigma1", "sigma2", "fs", "fc")  # σ2 > σ1 (Fs − Fc)/Fc
SYMBOLS = {"sigma1": "σ1", "sigma2": "σ2", "fs": "Fs", "fc": "Fc"}
UNITS = {"fc": "N·m", "fs": "N·m", "vs": "rad/s", "sigma0": "N·m/rad", "sigma1": "N·m·s/rad",
         "sigma2": "N·m·s/rad"}


def friction_fragment(result: FrictionResult, log: TrialLog, sources: list[str],
                      allow_nonpassive: bool = False) -> str:
    """The fragment's text; raises AnalysisError when it would not be a valid configuration,
    or not passive without ``allow_nonpassive``."""
    fitted = {j.joint: j for j in result.joints}
    config = log.rig_config_table.get("friction", {})
    lines = [f"# LuGre friction identified by vsctl identify-friction from {', '.join(sources)}",
             "# Keys are values the data identify (± one standard error in the comment) or, "
             "where",
             "# marked, assumed (--fill-assumed). Bounds are comments. A parameter not written "
             "is left",
             "# to the rig's configuration (-c rig.toml, or the reference rig).",
             "[friction]"]
    body: list[str] = []
    for key in KEYS:
        entries = [_entry(fitted.get(joint), key, joint) for joint in (1, 2)]
        values = [v for v, _ in entries]
        notes = [n for _, n in entries]
        if all(v is None for v in values):
            body += _comment(f"{key} not written, left to the rig's configuration: "
                             + _joined(notes))
            continue
        pair = []
        for i, v in enumerate(values):
            if v is None:
                v = _configured(config, key, i)
                notes[i] += " — the log's configured value written for it"
            pair.append(v)
        body += _comment(f"{key}: {UNITS[key]}; " + _joined(notes))
        body.append(f"{key} = [{pair[0]!r}, {pair[1]!r}]")
    bounds = _bounds(result)
    text = "\n".join(lines + body + bounds) + "\n"
    # per joint, the parameters of the passivity condition the fragment takes from the log's
    # configuration (not identified or assumed): a refusal names them
    configured = {j: [k for k in PASSIVITY_KEYS
                      if (f := fitted.get(j)) is None or f.params[k].known is None]
                  for j in (1, 2)}
    _check(text, log, allow_nonpassive, configured)
    return text


def _entry(fit: JointFit | None, key: str, joint: int) -> tuple[float | None, str]:
    """The value the fragment writes for ``joint`` (None: the configured one) and its note."""
    if fit is None:
        return None, f"joint {joint}: not fitted"
    e = fit.params[key]
    if e.status == IDENTIFIED and e.value is not None:
        return e.value, f"joint {joint}: identified ± {e.stderr:.2g}"
    if e.status == ASSUMED and e.value is not None:
        return e.value, f"joint {joint}: assumed, {e.note}"
    if e.status == BOUND and e.value is not None:
        sign = "≥" if e.side == "lower" else "≤"
        return None, f"joint {joint}: a {e.side} bound only, {key} {sign} {e.value:.6g}"
    return None, f"joint {joint}: not determined ({e.note})"


def _bounds(result: FrictionResult) -> list[str]:
    """One comment per bounded parameter, named by its side (fs_min = [...])."""
    out = []
    for key in KEYS:
        per = {j.joint: j.params[key] for j in result.joints
               if j.params[key].status == BOUND and j.params[key].value is not None}
        if not per:
            continue
        side = {e.side or "?" for e in per.values()}
        suffix = "min" if side == {"lower"} else "max" if side == {"upper"} else "bound"
        shown = ", ".join(f"joint {j}: {e.value:.6g}" for j, e in sorted(per.items()))
        out += _comment(f"{key}_{suffix}: {shown} {UNITS[key]} (a {'/'.join(sorted(side))} "
                        "bound the data guarantee, not a value of the parameter)")
    return out


def _joined(notes: list[str]) -> str:
    """Per-joint notes, once for both joints when they say the same."""
    rest = [n.split(": ", 1)[1] for n in notes]
    if len(rest) == 2 and rest[0] == rest[1]:
        return f"both joints: {rest[0]}"
    return "; ".join(notes)


def _comment(text: str) -> list[str]:
    return textwrap.wrap(text, 98, initial_indent="# ", subsequent_indent="#   ")


def _configured(config: dict[str, Any], key: str, i: int) -> float:
    try:
        return float(config[key][i])
    except (KeyError, IndexError, TypeError, ValueError):
        raise AnalysisError(f"joint {i + 1}: friction.{key} was not identified and the log's "
                            "configuration has no value for it; cannot write the pair") from None


def _check(text: str, log: TrialLog, allow_nonpassive: bool,
           configured: dict[int, list[str]]) -> None:
    top = tomllib.loads(text)
    for name, base in (("the log's configuration", log.rig_config_table),
                       ("the reference rig", default_table())):
        try:
            cfg = config_from_table(merge(base, top))
        except ConfigError as err:
            raise AnalysisError(f"the friction fragment merged over {name} is not a valid "
                                f"configuration ({err}); --fill-assumed writes every "
                                "parameter") from None
        if allow_nonpassive or base is not log.rig_config_table:
            continue  # passivity is the rig's: the set the data come from
        for j, p in enumerate(lugre_params_from_config(cfg.friction)):
            w = passivity_warning(p, j + 1)
            if w:
                open_keys = configured.get(j + 1, [])
                why = (f" ({', '.join(SYMBOLS[k] for k in open_keys)} of joint {j + 1} the "
                       f"log's configured value{'s' if len(open_keys) > 1 else ''}, not "
                       "identified; --fill-assumed chooses a passive σ1)" if open_keys else
                       "")
                raise AnalysisError(f"the friction fragment merged over {name}: {w}{why}; "
                                    "--allow-nonpassive writes it anyway")

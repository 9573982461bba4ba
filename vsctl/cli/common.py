"""Options and helpers shared by the commands.

Imported by every command module when ``vsctl --help`` lists them, so nothing heavy at the top:
the configuration loader, orjson and the library come in inside the functions that use them.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import click

if TYPE_CHECKING:
    from vsctl.config.schema import RigConfig

F = TypeVar("F", bound=Callable[..., Any])


def config_options(func: F) -> F:
    """``-c/--config FILE`` (repeatable, merged in order) and ``--set key=value``."""
    func = click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE",
                        help="Override a configuration value (TOML), e.g. "
                             "--set controller.kd=[10,1]. Repeatable.")(func)
    func = click.option("-c", "--config", "config_files", multiple=True,
                        type=click.Path(path_type=Path, dir_okay=False),
                        help="Rig configuration file (TOML), merged over the shipped reference "
                             "rig. Repeatable.")(func)
    return func


def build_config(config_files: tuple[Path, ...], overrides: tuple[str, ...]) -> RigConfig:
    from vsctl.config.load import load_config

    return load_config(config_files, overrides)


def user_toml(config_files: tuple[Path, ...]) -> str | None:
    """The configuration text as the user wrote it (for the log's rig.toml attachment)."""
    if not config_files:
        return None
    from vsctl.config.load import read_toml

    parts = []
    for path in config_files:
        read_toml(path)  # validates
        parts.append(f"# from {path}\n" + path.read_text("utf-8"))
    return "\n".join(parts)


def echo_json(obj: Any) -> None:
    import orjson

    click.echo(orjson.dumps(obj, option=orjson.OPT_INDENT_2 | orjson.OPT_SERIALIZE_NUMPY)
               .decode())


def fmt(x: float | None, spec: str = ".3f", unit: str = "") -> str:
    if x is None:
        return "—"
    return f"{x:{spec}}{(' ' + unit) if unit else ''}"


def read_token(path: Path) -> bytes:
    """The shared secret of a token file (surrounding whitespace ignored)."""
    from vsctl.errors import ConfigError

    try:
        token = path.read_bytes().strip()
    except OSError as err:
        raise ConfigError(f"--token-file {path}: cannot be read ({err.strerror})") from None
    if len(token) < 16:
        raise ConfigError(f"--token-file {path}: the token is {len(token)} bytes; use at "
                          "least 16 random bytes")
    return token

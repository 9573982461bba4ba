"""Print the configuration key table of docs/configuration.md (``python -m vsctl.config.docs``).
"""

from __future__ import annotations

from vsctl.config.fields import iter_field_docs
from vsctl.config.load import default_table, get_key
from vsctl.config.schema import RigConfig


def key_table() -> str:
    table = default_table()
    lines: list[str] = []
    section = None
    for key, unit, doc in iter_field_docs(RigConfig, ""):
        head = ".".join(key.split(".")[:-1])
        if head != section:
            lines += ["", f"### [{head}]", "", "| key | unit | default | meaning |",
                      "|---|---|---|---|"]
            section = head
        lines.append(f"| `{key}` | {unit or '—'} | `{get_key(table, key)}` | {doc} |")
    return "\n".join(lines)


if __name__ == "__main__":
    print(key_table())

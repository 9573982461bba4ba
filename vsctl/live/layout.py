"""The Foxglove layout of a vsctl trial: the paper's figures as panels (docs/live.md).

Built with the SDK's typed layout classes (``foxglove.layouts``); two user scripts derive what
the log has no field for: the pixel error x̂s − xsd and the configured torque limits. The shipped
``vsctl/live/vsctl-layout.json`` is this layout for the reference rig.
"""

from __future__ import annotations

import json
from importlib import resources
from typing import Any

from vsctl.config.schema import RigConfig
from vsctl.errors import VsctlError
from vsctl.logio import schemas as S

ERROR_TOPIC = "/vsctl/pixel_error"
LIMITS_TOPIC = "/vsctl/torque_limits"

_ERROR_SCRIPT = f"""// vsctl: pixel error x̂s − xsd the controller acted on [u, v] and its norm, px.
import {{ Input }} from "./types";

type Output = {{ u: number; v: number; norm: number }};

export const inputs = ["{S.TOPIC_STATE}"];
export const output = "{ERROR_TOPIC}";

export default function script(event: Input<"{S.TOPIC_STATE}">): Output | undefined {{
  const m = event.message as {{ xs_hat: number[]; xsd: number[] }};
  if (m.xs_hat[0] === null || m.xs_hat[1] === null) {{
    return undefined;
  }}
  const u = m.xs_hat[0] - m.xsd[0];
  const v = m.xs_hat[1] - m.xsd[1];
  return {{ u, v, norm: Math.hypot(u, v) }};
}}
"""


def _limits_script(tau_max: tuple[float, float]) -> str:
    return f"""// vsctl: the configured torque limits robot.tau_max, N·m, beside each torque sample.
import {{ Input }} from "./types";

type Output = {{ upper: number[]; lower: number[] }};

export const inputs = ["{S.TOPIC_TORQUE}"];
export const output = "{LIMITS_TOPIC}";

export default function script(_event: Input<"{S.TOPIC_TORQUE}">): Output {{
  return {{ upper: [{tau_max[0]!r}, {tau_max[1]!r}], lower: [{-tau_max[0]!r}, {-tau_max[1]!r}] }};
}}
"""


def build_layout(config: RigConfig) -> dict[str, Any]:
    """The layout for ``config`` (its torque limits), as the JSON object Foxglove imports."""
    try:
        import foxglove.layouts as fl
    except ImportError:
        raise VsctlError("making a layout for another configuration needs the Foxglove SDK: "
                         "pip install 'vsctl[live]' (the reference rig's layout ships with "
                         "vsctl: vsctl layout -o FILE without -c/--set)") from None

    def plot(title: str, series: list[tuple[str, str]], y_label: str,
             **extra: Any) -> Any:
        return fl.PlotPanel(title=title, config=fl.PlotConfig(
            paths=[fl.PlotSeries(value=value, label=label, enabled=True,
                                 timestamp_method="publishTime") for value, label in series],
            show_legend=True, legend_display="top", y_axis_label=y_label, **extra))

    def tab(title: str, *panels: Any) -> Any:
        content = panels[0] if len(panels) == 1 else fl.SplitContainer(
            direction="column", items=[fl.SplitItem(content=p) for p in panels])
        return fl.TabItem(title=title, content=content)

    cam, st, enc, tq = S.TOPIC_CAMERA, S.TOPIC_STATE, S.TOPIC_ENCODER, S.TOPIC_TORQUE
    image = fl.PlotPanel(title="image plane: landmark measured and desired (px)",
                         config=fl.PlotConfig(
        paths=[fl.PlotSeries(value=f"{cam}.xs[1]", label="measured xs",
                             x_value_path=f"{cam}.xs[0]", enabled=True, show_line=False),
               fl.PlotSeries(value=f"{st}.xsd[1]", label="desired xsd",
                             x_value_path=f"{st}.xsd[0]", enabled=True)],
        x_axis_val="custom", x_axis_path=fl.PlotXAxisPath(value=f"{cam}.xs[0]", enabled=True),
        x_axis_label="u (px)", y_axis_label="v (px)", show_legend=True, legend_display="top"))
    layout = fl.Layout(
        content=fl.TabContainer(tabs=[
            tab("image", image),
            tab("pixel error",
                plot("pixel error x̂s − xsd (px)", [(f"{ERROR_TOPIC}.u", "u"),
                                                    (f"{ERROR_TOPIC}.v", "v"),
                                                    (f"{ERROR_TOPIC}.norm", "|error|")], "px")),
            tab("joints",
                plot("joint angles (rad)", [(f"{enc}.q[0]", "q1"), (f"{enc}.q[1]", "q2")],
                     "rad"),
                plot("joint velocity, the rig's estimate (rad/s)",
                     [(f"{enc}.qd[0]", "q̇1"), (f"{enc}.qd[1]", "q̇2")], "rad/s")),
            tab("torques", *(
                plot(f"joint {j + 1} torque with its limits (N·m)",
                     [(f"{tq}.tau[{j}]", f"τ{j + 1} sent"),
                      (f"{tq}.tau_demand[{j}]", f"τ{j + 1} demand"),
                      (f"{LIMITS_TOPIC}.upper[{j}]", "+τmax"),
                      (f"{LIMITS_TOPIC}.lower[{j}]", "−τmax")], "N·m") for j in (0, 1))),
            tab("surfaces",
                plot("joint surface Ŝq (rad/s)",
                     [(f"{st}.sq_hat[0]", "Ŝq1"), (f"{st}.sq_hat[1]", "Ŝq2")], "rad/s"),
                plot("visual surface Ssδ (px/s)",
                     [(f"{st}.s_sdelta[0]", "Ssδ u"), (f"{st}.s_sdelta[1]", "Ssδ v")],
                     "px/s")),
            tab("events", fl.RawMessagesPanel(
                title="events", config=fl.RawMessagesConfig(topic_path=S.TOPIC_EVENTS))),
        ]),
        user_scripts={
            "vsctl-pixel-error": fl.UserScript(name="vsctl pixel error",
                                               source_code=_ERROR_SCRIPT),
            "vsctl-torque-limits": fl.UserScript(name="vsctl torque limits",
                                                 source_code=_limits_script(
                                                     config.robot.tau_max)),
        },
    )
    return dict(json.loads(layout.to_json()))


def shipped_layout_text() -> str:
    """The shipped layout (the reference rig's), as text."""
    return resources.files("vsctl.live").joinpath("vsctl-layout.json").read_text("utf-8")


def layout_text(layout: dict[str, Any]) -> str:
    return json.dumps(layout, indent=2, ensure_ascii=False) + "\n"

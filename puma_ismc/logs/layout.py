"""The Foxglove layout for episode logs (``assets/foxglove_layout.json``, generated here).

Regenerate the committed file with ``python -c 'from puma_ismc.logs import write_layout;
write_layout()'``; a test checks that it matches :func:`layout_json`.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from puma_ismc.resources import asset_path

LAYOUT_PATH = asset_path("foxglove_layout.json")
#: Instance id of the 3D panel's URDF layer (the robot from ``/robot_description``, its joints
#: driven by ``/joint_states``).
URDF_LAYER_ID = "puma-urdf"


def foxglove_layout() -> Any:
    """The Foxglove layout for episode logs: 3D view (a URDF layer loading ``/robot_description``
    with its joints driven by ``/joint_states``, plus ``/scene`` on the ``/tf`` tree), events,
    and plots of e, τ and τ0 per joint from ``/control`` and of q against q_ref."""
    from foxglove import layouts as L

    def plot(title: str, series: list[tuple[str, str]], ylabel: str) -> Any:
        return L.PlotPanel(
            title=title,
            config=L.PlotConfig(
                paths=[L.PlotSeries(value=v, label=lab, enabled=True) for v, lab in series],
                show_legend=True,
                legend_display="floating",
                y_axis_label=ylabel,
                is_synced=True,
            ),
        )

    three_d = L.ThreeDeePanel(
        title="PUMA 560",
        config=L.ThreeDeeConfig(
            follow_tf="world",
            topics={"/scene": L.BaseRendererSceneUpdateTopicSettings(visible=True)},
            layers={
                URDF_LAYER_ID: L.BaseRendererUrdfLayerSettings(
                    instance_id=URDF_LAYER_ID,
                    layer_id="foxglove.Urdf",
                    label="PUMA 560 (URDF)",
                    visible=True,
                    order=1,
                    source_type="topic",
                    topic="/robot_description",
                    control_mode="jointStates",
                    joint_states_topic="/joint_states",
                    display_mode="visual",
                )
            },
            camera_state=L.ThreeDeeCameraState(
                distance=2.8, perspective=True, phi=60.0, theta_offset=45.0, target=(0, 0, 0.6)
            ),
        ),
    )
    per_joint = [
        plot("tracking error e", [(f"/control.e[{i}]", f"e{i + 1}") for i in range(3)], "e"),
        plot("applied torque τ", [(f"/control.tau[{i}]", f"τ{i + 1}") for i in range(3)], "N·m"),
        plot(
            "ISMC integral τ0",
            [(f"/control.signals.tau0[{i}]", f"τ0_{i + 1}") for i in range(3)],
            "τ0",
        ),
        plot(
            "joints q and q_ref",
            [(f"/joint_states.joints[{i}].position", f"q{i + 1}") for i in range(3)]
            + [(f"/control.q_ref[{i}]", f"q_ref{i + 1}") for i in range(3)],
            "rad",
        ),
    ]
    left = L.SplitContainer(
        direction="column",
        items=[
            L.SplitItem(proportion=3, content=three_d),
            L.SplitItem(proportion=1, content=L.LogPanel(title="events")),
        ],
    )
    right = L.SplitContainer(
        direction="column", items=[L.SplitItem(proportion=1, content=p) for p in per_joint]
    )
    return L.Layout(
        content=L.SplitContainer(
            direction="row",
            items=[
                L.SplitItem(proportion=1, content=left),
                L.SplitItem(proportion=1, content=right),
            ],
        )
    )


def layout_json() -> str:
    """The layout of :func:`foxglove_layout` as the JSON text Foxglove imports."""
    return json.dumps(json.loads(foxglove_layout().to_json()), indent=2, sort_keys=True) + "\n"


def write_layout(path: str | Path = LAYOUT_PATH) -> Path:
    """Write the Foxglove layout (``assets/foxglove_layout.json`` by default)."""
    path = Path(path)
    path.write_text(layout_json())
    return path

"""The Foxglove layout of the view, built with foxglove-sdk's layout types and shipped as
``config/foxglove/sslrl.json`` (``python -m sslrl.view.layout`` rewrites it; a test keeps the two equal).

The file is in the form the Foxglove app's "Import layout" reads and its "Export layout" writes (``LayoutData`` of
``@foxglove/studio-base``: ``configById`` keyed by ``PanelType!id``, a react-mosaic ``layout`` tree of binary
splits, ``globalVariables``, ``userNodes``, ``playbackConfig``), not the SDK's own ``{"version", "content"}``
form, which the app's import takes for an empty layout. ``app_layout`` converts one into the other.

One screen: both cameras and the 3-D scene on top; the target's debug and mask images and the plots in the
middle; the operator's buttons, the driver's stop state and the status panels at the bottom. Images and plots
name the recording's topics too (``sslrl.view.topics``), so the same layout opens a bag."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import foxglove.layouts as fl

from sslrl.view import topics

LAYOUT_PATH = Path(__file__).resolve().parents[2] / "config" / "foxglove" / "sslrl.json"

# The operator's buttons: service, label, colour.
BUTTONS = [
    ("/sslrl/estop", "E-STOP", "#d32f2f"),
    ("/sslrl/resume", "Resume", "#388e3c"),
    ("/sslrl/pump_off", "Pump off", "#f57c00"),
    ("/sslrl/home", "Home", "#1976d2"),
    ("/sslrl/reset", "Reset episode", "#1976d2"),
    ("/sslrl/pause_learner", "Pause learner", "#616161"),
    ("/sslrl/resume_learner", "Resume learner", "#616161"),
]


def _image(topic: str, title: str) -> fl.ImagePanel:
    return fl.ImagePanel(title=title, config=fl.ImageConfig(image_mode=fl.ImageModeConfig(image_topic=topic)))


def _plot(title: str, *series: tuple[str, str]) -> fl.PlotPanel:
    return fl.PlotPanel(title=title, config=fl.PlotConfig(
        paths=[fl.PlotSeries(value=path, label=label, enabled=True, timestamp_method="receiveTime")
               for path, label in series],
        show_legend=True, legend_display="top", time_window_mode="sliding", following_view_width=120.0))


def _row(*panels, proportions=None) -> fl.SplitContainer:
    proportions = proportions or [1] * len(panels)
    return fl.SplitContainer(direction="row", items=[
        fl.SplitItem(proportion=p, content=panel) for p, panel in zip(proportions, panels, strict=True)])


def build_layout() -> fl.Layout:
    scene = fl.ThreeDeePanel(title="arm, cube, move box, keep-out (uarm_base)", config=fl.ThreeDeeConfig(
        follow_tf=topics.bag.BASE_FRAME, topics={topics.SCENE: fl.BaseRendererSceneUpdateTopicSettings(
            visible=True)}))
    cameras = _row(_image(topics.camera_image("top"), "top camera"),
                   _image(topics.camera_image("front"), "front camera"), scene, proportions=[1, 1, 1.3])
    plots = _row(
        _image(topics.TARGET_DEBUG, "target debug"), _image(topics.TARGET_MASK, "target mask"),
        _plot("reward and distance", (f"{topics.REWARD}.data", "reward"), (f"{topics.DISTANCE}.data", "distance m")),
        _plot("episode return", (f"{topics.EPISODE_RETURN}.data", "return")),
        _plot("step period", (f"{topics.STEP_PERIOD}.data", "seconds")),
        _plot("tip position", (f"{topics.POSE}.point.x", "x"), (f"{topics.POSE}.point.y", "y"),
              (f"{topics.POSE}.point.z", "z")))
    buttons = fl.SplitContainer(direction="column", items=[fl.SplitItem(content=fl.ServiceCallPanel(
        title=label, config=fl.ServiceCallConfig(service_name=name, request_payload="{}", button_text=label,
                                                 button_color=color, layout="horizontal", timeout_seconds=180.0)))
        for name, label, color in BUTTONS])
    stop = fl.IndicatorPanel(title="driver stop state", config=fl.IndicatorConfig(
        path=f"{topics.DRIVER}.stopped", style="background", fallback_color="#388e3c", fallback_label="running",
        rules=[fl.IndicatorRule(raw_value="true", operator="=", color="#d32f2f", label="STOPPED")]))
    target = fl.IndicatorPanel(title="target", config=fl.IndicatorConfig(
        path=f"{topics.TARGET_STATUS}.found", style="background", fallback_color="#757575",
        fallback_label="no target status yet",
        rules=[fl.IndicatorRule(raw_value="true", operator="=", color="#388e3c", label="cube found"),
               fl.IndicatorRule(raw_value="false", operator="=", color="#d32f2f",
                                label="NO TARGET (reason in the 3-D view)")]))
    status = _row(
        fl.SplitContainer(direction="column", items=[fl.SplitItem(content=stop, proportion=0.4),
                                                     fl.SplitItem(content=target, proportion=0.4),
                                                     fl.SplitItem(content=buttons, proportion=3)]),
        fl.RawMessagesPanel(title="learner", config=fl.RawMessagesConfig(topic_path=topics.LEARNER)),
        fl.RawMessagesPanel(title="driver", config=fl.RawMessagesConfig(topic_path=topics.DRIVER)),
        fl.RawMessagesPanel(title="node health", config=fl.RawMessagesConfig(topic_path=topics.HEALTH)),
        fl.RawMessagesPanel(title="operator calls", config=fl.RawMessagesConfig(topic_path=topics.OPERATOR_LOG)),
        proportions=[1, 1, 1, 1, 1])
    return fl.Layout(content=fl.SplitContainer(direction="column", items=[
        fl.SplitItem(proportion=3, content=cameras), fl.SplitItem(proportion=2, content=plots),
        fl.SplitItem(proportion=2.2, content=status)]))


# The SDK's panel types -> the app's (the 3-D panel is "3D" and the service call panel "CallService" there).
APP_PANEL_TYPES = {"ThreeDee": "3D", "ServiceCall": "CallService", "Image": "Image", "Plot": "Plot",
                   "Indicator": "Indicator", "RawMessages": "RawMessages"}
PANEL_TITLE_KEY = "foxglovePanelTitle"  # where the app keeps a panel's own title in its config


def app_layout(sdk_layout: dict) -> dict:
    """The SDK's layout tree as the app's LayoutData: each panel gets an id and its config in ``configById``; an
    n-way split becomes nested binary splits whose ``splitPercentage`` keeps the SDK's proportions."""
    config_by_id: dict[str, dict] = {}

    def node(content: dict):
        if content["type"] == "panel":
            panel_type = APP_PANEL_TYPES[content["panelType"]]
            panel_id = f"{panel_type}!sslrl{len(config_by_id) + 1}"
            config = dict(content.get("config", {}))
            if content.get("title"):
                config[PANEL_TITLE_KEY] = content["title"]
            config_by_id[panel_id] = config
            return panel_id
        if content["type"] != "split":
            raise ValueError(f"layout container {content['type']!r} has no conversion here")
        items = content["items"]
        weights = [float(i.get("proportion", 1.0)) for i in items]
        return binary(content["direction"], [node(i["content"]) for i in items], weights)

    def binary(direction: str, children: list, weights: list[float]):
        if len(children) == 1:
            return children[0]
        return {"direction": direction, "first": children[0],
                "second": binary(direction, children[1:], weights[1:]),
                "splitPercentage": round(100.0 * weights[0] / sum(weights), 3)}

    tree = node(sdk_layout["content"])
    return {"configById": config_by_id, "globalVariables": sdk_layout.get("variables", {}), "userNodes": {},
            "playbackConfig": {"speed": 1.0}, "layout": tree}


def layout_json() -> str:
    return json.dumps(app_layout(json.loads(build_layout().to_json())), indent=2) + "\n"


def main(argv: list[str] | None = None) -> int:
    path = Path((argv or sys.argv[1:] or [str(LAYOUT_PATH)])[0])
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(layout_json())
    print(f"layout written to {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

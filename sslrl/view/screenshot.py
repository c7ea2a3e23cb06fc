"""A PNG of what the view serves, arranged like the shipped layout: ``python -m sslrl.view.screenshot --url
ws://127.0.0.1:8765 --out view.png``. It connects as the Foxglove app does, listens for ``--seconds``, and draws
the newest frames, the 3-D scene (matplotlib, same entities), the plots and the status panels. It is a
composition of the served data, not a screenshot of the Foxglove app itself."""

from __future__ import annotations

import argparse
import sys
import textwrap
import time

import cv2
import numpy as np

from sslrl.view import topics
from sslrl.view.client import FoxgloveClient
from sslrl.view.layout import BUTTONS


def _jpeg(client: FoxgloveClient, topic: str):
    if not client.messages.get(topic):
        return None
    image = client.decode(topic, client.messages[topic][-1][1])
    frame = cv2.imdecode(np.frombuffer(image.data, np.uint8), cv2.IMREAD_UNCHANGED)
    return frame if frame.ndim == 2 else cv2.cvtColor(frame, cv2.COLOR_BGR2RGB)


def _series(client: FoxgloveClient, topic: str, field=lambda m: m["data"]):
    values = [(t / 1e9, field(client.decode(topic, p))) for t, p in client.messages.get(topic, [])]
    return np.array(values, float).reshape(-1, 2)


def compose(client: FoxgloveClient, out: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(18, 10.5), dpi=80)
    grid = fig.add_gridspec(3, 6, height_ratios=[3, 2, 2.2], hspace=0.35, wspace=0.25)
    fig.suptitle("sslrl view on a twin run: composed from the data the Foxglove bridge served (not an app screenshot)",
                 fontsize=12)

    def image_panel(cell, topic, title):
        ax = fig.add_subplot(cell)
        frame = _jpeg(client, topic)
        if frame is not None:
            ax.imshow(frame, cmap="gray" if frame.ndim == 2 else None)
        ax.set_title(f"{title}  {topic}", fontsize=9)
        ax.axis("off")

    image_panel(grid[0, 0:2], topics.camera_image("top"), "top camera")
    image_panel(grid[0, 2:4], topics.camera_image("front"), "front camera")
    ax3 = fig.add_subplot(grid[0, 4:6], projection="3d")
    if client.messages.get(topics.SCENE):
        scene = client.decode(topics.SCENE, client.messages[topics.SCENE][-1][1])
        for entity in scene.entities:
            for sphere in entity.spheres:
                p = sphere.pose.position
                ax3.scatter([p.x], [p.y], [p.z], s=80, c="tab:blue", label=entity.id)
            for cube in entity.cubes:
                p = cube.pose.position
                color = "tab:red" if entity.id == "cube" else "orange"
                ax3.scatter([p.x], [p.y], [p.z], s=120 if entity.id == "cube" else 30, marker="s", c=color,
                            alpha=1.0 if entity.id == "cube" else 0.3, label=entity.id)
            for line in entity.lines:
                pts = np.array([[q.x, q.y, q.z] for q in line.points])
                pairs = [pts[i:i + 2] for i in range(0, len(pts) - 1, 2 if line.type == 2 else 1)]
                color = {"move_box": "tab:green", "workspace": "gray", "action": "gold"}.get(entity.id, "k")
                for seg in pairs:
                    ax3.plot(seg[:, 0], seg[:, 1], seg[:, 2], color=color, lw=2 if entity.id == "action" else 0.8)
        ax3.set_xlabel("x m")
        ax3.set_ylabel("y m")
        ax3.set_zlabel("z m")
    ax3.set_title(f"3-D scene in uarm_base  {topics.SCENE}", fontsize=9)

    image_panel(grid[1, 0], topics.TARGET_DEBUG, "target debug")
    image_panel(grid[1, 1], topics.TARGET_MASK, "target mask")
    for cell, title, series in (
            (grid[1, 2], "reward, distance m", [(topics.REWARD, "reward"), (topics.DISTANCE, "distance")]),
            (grid[1, 3], "episode return", [(topics.EPISODE_RETURN, "return")]),
            (grid[1, 4], "step period s", [(topics.STEP_PERIOD, "period")])):
        ax = fig.add_subplot(cell)
        for topic, label in series:
            data = _series(client, topic)
            if len(data):
                ax.plot(data[:, 0] - data[0, 0], data[:, 1], ".-" if len(data) < 30 else "-", label=label)
        ax.set_title(title, fontsize=9)
        ax.legend(fontsize=7)
        ax.tick_params(labelsize=7)
    ax = fig.add_subplot(grid[1, 5])
    for axis in "xyz":
        data = _series(client, topics.POSE, lambda m, a=axis: m["point"][a])
        if len(data):
            ax.plot(data[:, 0] - data[0, 0], data[:, 1], label=axis)
    ax.set_title("tip position m", fontsize=9)
    ax.legend(fontsize=7)
    ax.tick_params(labelsize=7)

    ax = fig.add_subplot(grid[2, 0])
    ax.axis("off")
    driver = client.decode(topics.DRIVER, client.messages[topics.DRIVER][-1][1]) if client.messages.get(
        topics.DRIVER) else {}
    stopped = driver.get("stopped", False)
    ax.add_patch(plt.Rectangle((0, 0.86), 1, 0.13, color="#d32f2f" if stopped else "#388e3c"))
    ax.text(0.5, 0.925, "STOPPED" if stopped else "running", ha="center", va="center", color="w", fontsize=10)
    for i, (_name, label, color) in enumerate(BUTTONS):
        y = 0.74 - i * 0.12
        ax.add_patch(plt.Rectangle((0.05, y), 0.9, 0.1, color=color))
        ax.text(0.5, y + 0.05, label, ha="center", va="center", color="w", fontsize=9)
    ax.set_xlim(0, 1)
    ax.set_ylim(-0.1, 1)
    for col, (topic, title) in enumerate(((topics.LEARNER, "learner"), (topics.DRIVER, "driver"),
                                          (topics.HEALTH, "node health"), (topics.OPERATOR_LOG, "operator calls")),
                                         start=1):
        ax = fig.add_subplot(grid[2, col] if col < 4 else grid[2, 4:6])
        ax.axis("off")
        ax.set_title(f"{title}  {topic}", fontsize=9)
        text = ""
        if client.messages.get(topic):
            message = client.decode(topic, client.messages[topic][-1][1])
            if topic == topics.HEALTH:
                message = {"nodes": message["nodes"], "rates_hz": {k: v for k, v in message["topic_rates_hz"].items()
                                                                   if v}}
            if topic == topics.DRIVER:
                message = {k: message["values"].get(k) for k in ("backend", "connected", "real_time", "refused",
                                                                  "watchdog_stops")} | {"stopped": stopped}
            lines = (f"{k}: {v}" for k, v in (message.items() if isinstance(message, dict) else []))
            text = "\n".join(textwrap.fill(line, 70 if col == 4 else 44, subsequent_indent="  ") for line in lines)
        ax.text(0, 1, text[:1200], va="top", family="monospace", fontsize=7)
    fig.savefig(out, bbox_inches="tight")
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--url", default="ws://127.0.0.1:8765")
    parser.add_argument("--seconds", type=float, default=30.0, help="how long to collect")
    parser.add_argument("--out", required=True, help="PNG to write")
    args = parser.parse_args(argv)
    client = FoxgloveClient(args.url)
    try:
        client.wait(lambda: len(client.channels) >= 15, 30, "the view's channels")
        for topic in client.channels:
            client.subscribe(topic)
        time.sleep(args.seconds)
        compose(client, args.out)
    finally:
        client.close()
    print(f"screenshot written to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

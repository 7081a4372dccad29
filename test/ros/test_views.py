"""The shipped views (rviz/mission.rviz for RViz2, rviz/foxglove_layout.json for Foxglove) parse
and show only topics the paper's graph publishes: a renamed topic would leave a view blank."""
import json
import re

import yaml

from angle_coverage_ros.core.parameters import load_parameters
from angle_coverage_ros.paths import default_config
from angle_coverage_ros.ros.interface import (MAP_TOPIC, MARKERS_TOPIC, OBJECTIVE_TOPIC,
                                              TEAM_STATUS_TOPIC, cmd_topic, pose_topic)
from angle_coverage_ros.ros.settings import load_settings
from support import REPO


def graph_topics() -> set[str]:
    p, ros = load_parameters(default_config()), load_settings(default_config())
    return ({MAP_TOPIC, MARKERS_TOPIC, OBJECTIVE_TOPIC, TEAM_STATUS_TOPIC}
            | {pose_topic(ros, i + 1) for i in range(p.n)}
            | {cmd_topic(ros, i + 1) for i in range(p.n)})


def rviz_topics(node) -> list[str]:
    """Every display's subscribed topic (RViz's map-update topic follows the map's by itself)."""
    out = []
    if isinstance(node, dict):
        for key, value in node.items():
            if key == "Topic" and isinstance(value, dict) and "Value" in value:
                out.append(value["Value"])
            else:
                out += rviz_topics(value)
    elif isinstance(node, list):
        for value in node:
            out += rviz_topics(value)
    return out


def test_the_rviz_view_shows_the_graphs_topics():
    doc = yaml.safe_load((REPO / "rviz" / "mission.rviz").read_text())
    topics = rviz_topics(doc)
    assert MAP_TOPIC in topics and MARKERS_TOPIC in topics
    assert set(topics) <= graph_topics(), set(topics) - graph_topics()


def test_the_foxglove_layout_shows_the_graphs_topics():
    text = (REPO / "rviz" / "foxglove_layout.json").read_text()
    json.loads(text)
    topics = set(re.findall(r'"(/[A-Za-z0-9_/]+)', text))
    assert OBJECTIVE_TOPIC in topics
    assert topics <= graph_topics(), topics - graph_topics()

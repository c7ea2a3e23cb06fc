"""ros_nodes.params on real rclpy nodes: integers for floats, wrong types and unknown names as one-line errors."""

from __future__ import annotations

import pytest
import rclpy
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter

from ros_nodes.params import declare, declare_all, mm, refuse_unknown


@pytest.fixture()
def make_node():
    context = Context()
    rclpy.init(context=context)
    nodes = []

    def make(**overrides) -> Node:
        node = Node("params_probe", context=context,
                    parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()])
        nodes.append(node)
        return node

    yield make
    for node in nodes:
        node.destroy_node()
    rclpy.try_shutdown(context=context)


def test_integers_are_accepted_where_floats_are_declared(make_node):
    node = make_node(speed=200, box=[1, 2, 3], count=4)
    values = declare_all(node, {"speed": (150.0, "mm/s"), "box": ([0.0, 0.0, 0.0], "m"), "count": (1, "n")})
    assert values == {"speed": 200.0, "box": [1.0, 2.0, 3.0], "count": 4}
    assert isinstance(values["speed"], float) and isinstance(values["count"], int)


def test_a_wrong_type_is_a_one_line_error_naming_the_parameter(make_node):
    node = make_node(speed="fast")
    with pytest.raises(ValueError, match=r"params_probe: parameter speed must be a float like 150.0 \(mm/s\), "
                                         r"got 'fast'"):
        declare(node, "speed", 150.0, "mm/s")


def test_unknown_parameters_are_refused_naming_them_and_the_known_ones(make_node):
    node = make_node(speed=1.0, bogus=1, spead=2.0)
    declare(node, "speed", 150.0, "mm/s")
    with pytest.raises(ValueError, match=r"unknown parameter\(s\) bogus, spead; known parameters: speed"):
        refuse_unknown(node)
    clean = make_node(speed=1.0)
    declare(clean, "speed", 150.0, "mm/s")
    refuse_unknown(clean)


def test_an_old_mm_name_is_refused_naming_the_new_name_and_unit(make_node):
    # Given with the new name's declaration: refused there, before the node uses the new name's default.
    node = make_node(speed_mm_per_s=150.0)
    with pytest.raises(ValueError, match=r"^params_probe: parameter speed_mm_per_s was renamed speed_m_per_s \(m/s\)$"):
        declare(node, "speed_m_per_s", 0.15, "m/s")
    # Declared another way (rclpy's own declare_parameter): refuse_unknown names the replacement.
    other = make_node(heights_mm=[30.0])
    other.declare_parameter("heights_m", [0.03])
    with pytest.raises(ValueError, match=r"^params_probe: parameter heights_mm was renamed heights_m \(metres\)$"):
        refuse_unknown(other)
    # A node without the new name: the old one is simply unknown there.
    unrelated = make_node(cube_size_mm=25.0)
    declare(unrelated, "speed", 1.0, "m/s")
    with pytest.raises(ValueError, match=r"unknown parameter\(s\) cube_size_mm; known parameters: speed"):
        refuse_unknown(unrelated)


def test_mm_converts_metres_without_float_noise():
    assert mm(0.11) == 110.0 and mm([0.03, 0.07, -0.19]) == [30.0, 70.0, -190.0]
    assert mm(0.0025) == 2.5

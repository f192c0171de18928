"""mic_node's parameters declared from its spec, in this process (no other node): every entry
given a value of the wrong type, and one out of its range, stops the node with one line naming
it; an integer for a double is taken as one."""

from __future__ import annotations

from typing import Any

import pytest
from rclpy.context import Context
from rclpy.parameter import Parameter

from mic_controller.mic_node import MicNode
from mic_controller.parameters import Param
from mic_controller.ros_runtime import StartupError
from mic_controller.rules.node_config import SPEC

pytestmark = pytest.mark.ros

WRONG_TYPE: dict[str, Any] = {
    "string": 7,
    "bool": "yes",
    "integer": "many",
    "double": "fast",
    "doubles": "fast",
}


def refusal(context: Context, name: str, value: Any) -> str:
    overrides = [Parameter("scenario", value="paper_1dof"), Parameter(name, value=value)]
    with pytest.raises(StartupError) as error:
        MicNode(context=context, parameter_overrides=overrides[name == "scenario" :])
    return str(error.value)


def out_of_range(param: Param) -> Any:
    if param.choices:
        return "no_such_choice"
    if param.kind == "doubles":
        return [1.0] * ((param.length or 1) + 1)
    if param.minimum is not None:
        return param.minimum - 1.0
    return None


@pytest.mark.parametrize("param", SPEC.params, ids=SPEC.names())
def test_a_wrong_value_of_each_parameter_stops_mic_node_naming_it(
    rclpy_context: Context, param: Param
) -> None:
    message = refusal(rclpy_context, param.name, WRONG_TYPE[param.kind])
    assert message.startswith(f"mic_node: parameter '{param.name}'"), message
    assert "\n" not in message
    bad = out_of_range(param)
    if bad is not None:
        message = refusal(rclpy_context, param.name, bad)
        assert message.startswith(f"mic_node: parameter '{param.name}' must be "), message


def test_an_integer_for_a_double_is_taken_as_one(rclpy_context: Context) -> None:
    node = MicNode(
        context=rclpy_context,
        parameter_overrides=[
            Parameter("scenario", value="paper_1dof"),
            Parameter("control_rate_hz", value=500),
            Parameter("object_k_p", value=[100, 100, 100, 1, 1, 1]),
        ],
    )
    try:
        assert node.config.control_rate_hz == 500.0
        assert node.get_parameter("object_k_p").value == [100.0, 100.0, 100.0, 1.0, 1.0, 1.0]
    finally:
        node.destroy_node()


def test_an_estimator_the_study_does_not_show_bounded_stops_mic_node_saying_why(
    rclpy_context: Context,
) -> None:
    """dual_arm_box with fd2 (no filter, 1 kHz): refused at start with one line naming the
    parameter, the reason and the study (mic_controller.rules.estimator_policy)."""
    overrides = [Parameter("scenario", value="dual_arm_box"), Parameter("estimator", value="fd2")]
    with pytest.raises(StartupError) as error:
        MicNode(context=rclpy_context, parameter_overrides=overrides)
    message = str(error.value)
    assert message.startswith(
        "mic_node: parameter 'estimator': fd2 without a filter at 1000 Hz is not shown bounded"
    ), message
    assert "docs/estimator_study.md" in message and "allow_unbounded_estimator" in message
    assert "\n" not in message


def test_allow_unbounded_estimator_lets_it_run_with_the_warning(rclpy_context: Context) -> None:
    node = MicNode(
        context=rclpy_context,
        parameter_overrides=[
            Parameter("scenario", value="dual_arm_box"),
            Parameter("estimator", value="fd2"),
            Parameter("allow_unbounded_estimator", value=True),
        ],
    )
    try:
        assert node.config.estimator == "fd2"
        warning = node.config.estimator_warning
        assert warning is not None and "docs/estimator_study.md" in warning
    finally:
        node.destroy_node()

"""Parameters as a ROS user meets them: a real controller_node and simulator_node process,
asked through their real DescribeParameters / SetParameters / GetParameters services from an
rclpy client (what `ros2 param describe/set/get` send), and a live change reaching the QP."""
import math
import signal
import subprocess
import sys

import pytest
import rclpy
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import DescribeParameters, GetParameters, SetParameters

from angle_coverage_ros.launcher.supervisor import run_environment
from angle_coverage_ros.paths import default_config
from support import node_result

CONTROLLER = "/drone1/controller_node"


def value(v) -> ParameterValue:
    if isinstance(v, str):
        return ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=v)
    if isinstance(v, list):
        return ParameterValue(type=ParameterType.PARAMETER_DOUBLE_ARRAY, double_array_value=v)
    if isinstance(v, bool):
        return ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=v)
    return ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=v)


class ParamClient:
    def __init__(self, node, ex, target):
        self.node, self.ex, self.target = node, ex, target

    def call(self, srv, name, request):
        client = self.node.create_client(srv, f"{self.target}/{name}")
        assert client.wait_for_service(timeout_sec=60), f"no {self.target}/{name}"
        future = client.call_async(request)
        self.ex.spin_until_future_complete(future, timeout_sec=30)
        assert future.done()
        return future.result()

    def set(self, **values):
        req = SetParameters.Request(parameters=[Parameter(name=k.replace("__", "."), value=value(v))
                                                for k, v in values.items()])
        return self.call(SetParameters, "set_parameters", req).results

    def describe(self, *names):
        return self.call(DescribeParameters, "describe_parameters",
                         DescribeParameters.Request(names=list(names))).descriptors

    def get(self, *names):
        return self.call(GetParameters, "get_parameters",
                         GetParameters.Request(names=list(names))).values


@pytest.fixture(scope="module")
def graph(tmp_path_factory):
    """drone 1's controller and the simulator, free-running, as ros2 run starts them."""
    domain = 131
    env = run_environment(domain)
    base = ["--ros-args", "--params-file", str(default_config()), "-p", "ros.timing:=free_running"]
    logs = tmp_path_factory.mktemp("graph")
    runs = ((logs / "controller.log", ["angle_coverage_ros.ros.controller_node", *base, "-r",
                                       "__ns:=/drone1", "-p", "drone_id:=1"]),
            (logs / "simulator.log", ["angle_coverage_ros.ros.simulator_node", *base]))
    procs = [subprocess.Popen([sys.executable, "-m", *argv], env=env, stdout=open(log, "wb"),
                              stderr=subprocess.STDOUT) for log, argv in runs]
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    node = rclpy.create_node("param_client", context=ctx)
    ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    yield node, ex
    node.destroy_node()
    rclpy.shutdown(context=ctx)
    for p in procs:
        p.send_signal(signal.SIGINT)
    for p, (log, _) in zip(procs, runs):
        code = p.wait(30)
        assert node_result(code, log.read_text(errors="replace")) == 0, log


def test_describe_shows_ranges_choices_and_what_is_read_only(graph):
    c = ParamClient(*graph, CONTROLLER)
    sigma, gamma, vmax, solver, drone = c.describe("coverage.sigma", "coverage.gamma",
                                                   "team.velocity_max", "control.solver",
                                                   "drone_id")
    assert sigma.read_only and not gamma.read_only and not vmax.read_only and drone.read_only
    r = sigma.floating_point_range[0]
    assert (r.from_value, r.to_value) == (0.0, math.inf)
    assert "one of: daqp, quadprog, cvxopt, osqp" in solver.additional_constraints
    assert "width of the performance function" in sigma.description
    # the paper's team of three
    assert [(r.from_value, r.to_value) for r in drone.integer_range] == [(1, 3)]
    readers, seed = c.describe("expected_readers", "ros.emulator.seed")
    assert [(r.from_value, r.to_value) for r in readers.integer_range] == [(0, 2 ** 63 - 1)]
    assert [(r.from_value, r.to_value) for r in seed.integer_range] == [(-2 ** 63, 2 ** 63 - 1)]


def test_start_only_parameters_are_refused_with_the_reason(graph):
    c = ParamClient(*graph, CONTROLLER)
    (r,) = c.set(coverage__sigma=0.2)
    assert not r.successful and "read-only" in r.reason
    (r,) = c.set(coverage__delta="abc")
    assert not r.successful and "read-only" in r.reason
    (v,) = c.get("coverage.sigma")
    assert v.double_value == 0.1                                  # unchanged


def test_live_parameters_go_through_the_validation(graph):
    c = ParamClient(*graph, CONTROLLER)
    (r,) = c.set(coverage__gamma=0.0)
    assert not r.successful and "'coverage.gamma'" in r.reason and "must be > 0" in r.reason
    (r,) = c.set(coverage__gamma="abc")
    assert not r.successful and "'coverage.gamma'" in r.reason and "number" in r.reason
    (r,) = c.set(coverage__gamma=-1.0)                            # below the descriptor's range
    assert not r.successful
    (r,) = c.set(team__velocity_max=[0.5])
    assert not r.successful and "'team.velocity_max'" in r.reason and "2 elements" in r.reason
    assert c.get("coverage.gamma")[0].double_value == 0.1
    (r,) = c.set(coverage__gamma=0.2)
    assert r.successful, r.reason
    assert c.get("coverage.gamma")[0].double_value == 0.2
    r = c.set(team__velocity_min=[-0.05, -0.05], team__velocity_max=[0.05, 0.05])
    assert all(x.successful for x in r), [x.reason for x in r]
    # back out to the start-up box +-0.5 (config/paper.yaml) is allowed, past it is not
    (r,) = c.set(team__velocity_max=[0.5, 0.5])
    assert r.successful, r.reason
    (r,) = c.set(team__velocity_max=[0.6, 0.5])
    assert not r.successful and "'team.velocity_max' = [0.6, 0.5]" in r.reason
    assert "within the input box the mission started with, [-0.5, -0.5] to [0.5, 0.5]" in r.reason
    assert list(c.get("team.velocity_max")[0].double_array_value) == [0.5, 0.5]


def test_use_sim_time_cannot_change_in_flight(graph):
    c = ParamClient(*graph, CONTROLLER)
    (r,) = c.set(use_sim_time=True)
    assert not r.successful
    assert "'use_sim_time' = True: set at start only (this node started with False" in r.reason
    assert c.get("use_sim_time")[0].bool_value is False
    (r,) = c.set(use_sim_time=False)                               # no change: accepted
    assert r.successful, r.reason


def test_the_simulator_refuses_sim_time(graph):
    c = ParamClient(*graph, "/simulator_node")
    (r,) = c.set(use_sim_time=True)
    assert not r.successful and "'use_sim_time'" in r.reason and "/clock" in r.reason

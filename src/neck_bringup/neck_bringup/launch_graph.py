"""
One description of a graph for both starters: `neck-run graph FILE` and `ros2 launch`.

`launch_plan(graph_file, overrides)` turns a graph file (config/*_graph.yaml, read by the
runner's own `load_graph`) into plain entries, one per node, with the runner's semantics:
`respawn`, and shutting the whole launch down when an `exit_shuts_down` node exits or a
required node dies. `launch_description(...)` builds the launch_ros actions from that plan
on a full ROS 2 install (launch is not installable from the pip wheels; the plan is what the
tests check: tests/test_graph_transport.py). The DDS confinement of the workspace
(LOCALHOST, the loopback Fast DDS profile) is set for every node.
"""

import pathlib

from neck_bringup.dds import confine_to_loopback
from neck_bringup.runner import load_graph


def launch_plan(graph_file, overrides=None):
    """
    Return one entry per node: {package, executable, name, parameters, arguments, ...}.

    Keys besides those: respawn, shutdown_on_exit, prefix.

    overrides: {node name: {parameter: value}} added after the node's parameter files (as
    the runner's `-p` overrides are). prefix: the command prefix that gives the node its CPU
    placement (`taskset -c ...`, from the graph's `cpus:`), None without one. Raises
    RunnerError like the runner for a bad file.
    """
    overrides = overrides or {}
    plan = []
    for spec in load_graph(graph_file):
        values = {}
        for override in spec.param_overrides:
            key, _, value = override.partition(':=')
            values[key] = value
        values.update(overrides.get(spec.name, {}))
        plan.append({
            'package': spec.package, 'executable': spec.executable, 'name': spec.name,
            'parameters': [*spec.parameters, *([values] if values else [])],
            'arguments': list(spec.arguments), 'respawn': spec.respawn,
            # The runner ends the graph when such a node exits (exit_shuts_down) or when a
            # required node that is not respawned dies.
            'shutdown_on_exit': spec.exit_shuts_down or (spec.required and not spec.respawn),
            'prefix': (None if spec.cpus is None
                       else f'taskset -c {",".join(map(str, spec.cpus))}'),
        })
    return plan


def launch_description(graph_file, overrides=None):
    """Return a launch.LaunchDescription of `graph_file` (needs ros2 launch installed)."""
    from launch import LaunchDescription
    from launch.actions import EmitEvent, RegisterEventHandler, SetEnvironmentVariable
    from launch.event_handlers import OnProcessExit
    from launch.events import Shutdown
    from launch_ros.actions import Node
    entities = [SetEnvironmentVariable(key, value)
                for key, value in confine_to_loopback({}).items()]
    for entry in launch_plan(pathlib.Path(graph_file), overrides):
        node = Node(package=entry['package'], executable=entry['executable'],
                    name=entry['name'], parameters=entry['parameters'],
                    arguments=entry['arguments'], respawn=entry['respawn'], output='screen',
                    prefix=entry['prefix'])
        entities.append(node)
        if entry['shutdown_on_exit']:
            entities.append(RegisterEventHandler(OnProcessExit(
                target_action=node,
                on_exit=[EmitEvent(event=Shutdown(reason=f'{entry["name"]} exited'))])))
    return LaunchDescription(entities)

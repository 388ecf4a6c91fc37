# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""launch/cdpc.launch.py, statically (test_ros2_cli.py runs it with the real ros2 launch)."""

import ast
import os
import re

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
LAUNCH = os.path.join(ROOT, 'launch', 'cdpc.launch.py')


def _calls(tree, name):
    return [n for n in ast.walk(tree) if isinstance(n, ast.Call)
            and getattr(n.func, 'id', getattr(n.func, 'attr', None)) == name]


def test_launch_file_names_installed_executables_and_shipped_configs():
    with open(LAUNCH, encoding='utf-8') as f:
        tree = ast.parse(f.read(), LAUNCH)
    with open(os.path.join(ROOT, 'setup.py'), encoding='utf-8') as f:
        entry_points = set(re.findall(r"'(\w+) = cdpc_ros\.", f.read()))
    executables = {kw.value.value for call in _calls(tree, 'Node') + _calls(tree, 'LifecycleNode')
                   for kw in call.keywords if kw.arg == 'executable'}
    assert executables == {'statics_node', 'kinematics_node', 'motor_bridge_node',
                           'simulated_crane'}
    assert executables <= entry_points
    configs = {n.value for n in ast.walk(tree) if isinstance(n, ast.Constant)
               and isinstance(n.value, str) and n.value.endswith('.yaml')}
    assert configs == {'crane.yaml', 'drives.yaml', 'drives_sim.yaml'}
    for c in configs:
        assert os.path.exists(os.path.join(ROOT, 'config', c))
    names = {kw.value.value for call in _calls(tree, 'Node') + _calls(tree, 'LifecycleNode')
             for kw in call.keywords if kw.arg == 'name'}
    assert names == {'statics', 'kinematics', 'motor_bridge', 'cdpc_plant'}   # their own names
    assert [f.name for f in tree.body if isinstance(f, ast.FunctionDef)] == [
        '_on', '_bridge', '_kinematics', '_dds', 'generate_launch_description']


def test_launch_file_is_installed():
    share = os.path.join(ROOT, 'install', 'cdpc_ros', 'share', 'cdpc_ros', 'launch')
    assert os.path.exists(os.path.join(share, 'cdpc.launch.py'))


def test_rviz_config_shows_the_markers_in_the_kinematics_frame():
    """rviz/cdpc.rviz: cdpc/markers with the publisher's (latched) QoS; the fixed frame world,
    the root of the static transform to the markers' frame (frame_id)."""
    from builtin_interfaces.msg import Time
    import yaml

    from cdpc_ros.kinematics.parameters import PARAMETERS
    from cdpc_ros.paths import default_crane
    from cdpc_ros.ros import frames
    from cdpc_ros.ros.qos import LATCHED_QOS

    with open(os.path.join(ROOT, 'rviz', 'cdpc.rviz')) as f:
        rviz = yaml.safe_load(f)
    manager = rviz['Visualization Manager']
    frame = next(default for name, default, _, _ in PARAMETERS if name == 'frame_id')
    assert manager['Global Options']['Fixed Frame'] == frames.WORLD
    parents = {t.child_frame_id: t.header.frame_id
               for t in frames.static_frames(default_crane(), Time(), frame).transforms}
    assert parents[frame] == frames.WORLD
    markers = [d for d in manager['Displays'] if d['Class'] == 'rviz_default_plugins/MarkerArray']
    assert len(markers) == 1 and markers[0]['Enabled']
    topic = markers[0]['Topic']
    assert topic['Value'] == '/cdpc/markers'
    assert topic['Durability Policy'] == 'Transient Local' and LATCHED_QOS.durability.name == \
        'TRANSIENT_LOCAL'
    assert topic['Reliability Policy'] == 'Reliable' and LATCHED_QOS.reliability.name == \
        'RELIABLE'
    installed = os.path.join(ROOT, 'install', 'cdpc_ros', 'share', 'cdpc_ros', 'rviz',
                             'cdpc.rviz')
    assert os.path.isfile(installed), 'make setup installs rviz/ to share'


def test_the_simulated_crane_is_built_from_the_sim_files_and_the_nodes_are_not():
    """sim_crane:= and sim_drives:= reach the simulated crane's --crane and --drives, and only
    them: the nodes keep crane_config (a true crane for the plant, the nominal for the nodes)."""
    with open(LAUNCH, encoding='utf-8') as f:
        tree = ast.parse(f.read(), LAUNCH)
    declared = {c.args[0].value for c in _calls(tree, 'DeclareLaunchArgument')}
    assert {'sim_crane', 'sim_drives'} <= declared
    (plant,) = [c for c in _calls(tree, 'Node') if any(
        kw.arg == 'executable' and kw.value.value == 'simulated_crane' for kw in c.keywords)]
    arguments = next(kw.value for kw in plant.keywords if kw.arg == 'arguments')
    items = arguments.elts
    for flag, name in (('--crane', 'sim_crane'), ('--drives', 'sim_drives')):
        k = [i for i, e in enumerate(items) if isinstance(e, ast.Constant) and e.value == flag]
        assert k, flag
        value = items[k[0] + 1]
        assert isinstance(value, ast.Call) and value.func.id == 'LaunchConfiguration' \
            and value.args[0].value == name, ast.dump(value)
    uses = [c for c in _calls(tree, 'LaunchConfiguration')
            if c.args and isinstance(c.args[0], ast.Constant)
            and c.args[0].value in ('sim_crane', 'sim_drives')]
    assert len(uses) == 2                 # the simulated crane's two arguments, nothing else


def _started(**args):
    """Executables the launch file starts for these launch arguments: the arguments declared
    and checked, and each node's condition evaluated, by the launch API as ros2 launch does
    (nothing is run)."""
    import importlib.util

    from launch import LaunchContext
    from launch.actions import DeclareLaunchArgument
    from launch.utilities import perform_substitutions
    from launch_ros.actions import Node

    spec = importlib.util.spec_from_file_location('cdpc_launch', LAUNCH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    context = LaunchContext()
    context.launch_configurations.update(args)
    entities = module.generate_launch_description().entities
    declared = [e for e in entities if isinstance(e, DeclareLaunchArgument)]
    assert set(args) <= {e.name for e in declared}, args
    for e in declared:
        e.execute(context)          # the default where not given; a value not in choices raises

    def text(v):
        return v if isinstance(v, str) else perform_substitutions(context, v)

    return sorted(text(e.node_executable) for e in entities if isinstance(e, Node)
                  and (e.condition is None or e.condition.evaluate(context)))


@pytest.mark.parametrize('nodes, simulate, want', [
    ('all', 'true', ['kinematics_node', 'motor_bridge_node', 'simulated_crane', 'statics_node']),
    ('all', 'false', ['kinematics_node', 'motor_bridge_node', 'statics_node']),
    ('crane', 'true', ['motor_bridge_node', 'simulated_crane']),
    ('crane', 'false', ['motor_bridge_node']),
    ('operator', 'true', ['kinematics_node', 'statics_node']),
    ('operator', 'false', ['kinematics_node', 'statics_node']),
])
def test_each_host_starts_its_own_part_of_the_crane(nodes, simulate, want):
    """nodes:=crane is the host wired to the CAN bus, nodes:=operator the other one; together
    they are nodes:=all, each node on one host."""
    assert _started(nodes=nodes, simulate=simulate) == want


def test_an_unknown_host_is_refused_with_the_choices():
    assert _started(simulate='true') == _started(nodes='all', simulate='true')
    with pytest.raises(Exception, match=r'"nodes" provided value "bridge" is not valid.*'
                       r'all.*crane.*operator'):
        _started(nodes='bridge')

"""The entry points find a venv install without a sourced workspace."""

from alqg_ros.ament_env import ensure_ament_prefix


def _prefix_with_index(tmp_path):
    marker = tmp_path / 'share' / 'ament_index' / 'resource_index' / 'packages' / 'alqg_ros'
    marker.parent.mkdir(parents=True)
    marker.write_text('')
    return str(tmp_path)


def test_an_install_prefix_with_the_index_is_exported(tmp_path):
    environ = {}
    assert ensure_ament_prefix(_prefix_with_index(tmp_path), environ)
    assert environ == {'AMENT_PREFIX_PATH': str(tmp_path)}


def test_a_prefix_without_the_index_is_not(tmp_path):
    environ = {}
    assert not ensure_ament_prefix(str(tmp_path), environ)
    assert environ == {}


def test_a_prefix_set_by_the_user_is_kept(tmp_path):
    environ = {'AMENT_PREFIX_PATH': '/opt/ros/jazzy'}
    assert not ensure_ament_prefix(_prefix_with_index(tmp_path), environ)
    assert environ == {'AMENT_PREFIX_PATH': '/opt/ros/jazzy'}

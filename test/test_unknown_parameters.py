"""An override naming no declared parameter is a start-up error naming it (exit 2, one FATAL line)
in every node: ``-p`` on the command line and a ``--params-file`` block (its ``/**/<node>``
wildcard, as config/*.yaml are written); a block for another node in the same file is left alone."""
import pytest
from nodetools import run_to_exit

from efw_ros.core.model_sources import wing_modal_model

NODES = {"servo_node": "efw_ros.ros.servo_node", "wing_node": "efw_ros.ros.wing_node",
         "command_player": "efw_ros.ros.command_player"}


@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory):
    d = str(tmp_path_factory.mktemp("modes_cache"))
    wing_modal_model(cache_dir=d)
    return d


def fatal_lines(out):
    return [ln for ln in out.splitlines() if "[FATAL]" in ln]


@pytest.mark.parametrize("node", NODES)
@pytest.mark.parametrize("source", ["-p", "params-file"])
def test_an_unknown_parameter_is_a_start_up_error_naming_it(node, source, tmp_path, cache_dir):
    params = {"cache_dir": cache_dir} if node == "wing_node" else {}
    files = []
    if source == "-p":
        params["publish_rate"] = 1000.0          # publish_rate_hz misspelt
    else:
        f = tmp_path / "params.yaml"
        # a block for another node (ignored) and this node's wildcard block with the misspelt name
        f.write_text(f"/**/some_other_node:\n  ros__parameters:\n    publish_rate: 1.0\n"
                     f"/**/{node}:\n  ros__parameters:\n    use_sim_time: false\n    publish_rate: 1000.0\n")
        files = [f]
    rc, out = run_to_exit(NODES[node], params, params_files=files, timeout=60)
    assert rc == 2, out
    fatal = fatal_lines(out)
    assert len(fatal) == 1 and "publish_rate:" in fatal[0] and "no such parameter" in fatal[0], out
    assert "Traceback" not in out


def test_blocks_for_other_nodes_and_declared_names_pass(tmp_path):
    """A file holding wing_node's block (n_modes: a name the player lacks) and the player's own:
    the player gets past the parameter check (and, with nobody subscribed, ends with status 1
    after the 0.3 s wait its block sets)."""
    f = tmp_path / "both.yaml"
    f.write_text("/**/wing_node:\n  ros__parameters:\n    n_modes: 4\n"
                 "/**/command_player:\n  ros__parameters:\n    wait_for_subscribers: 0.3\n    min_subscribers: 1\n")
    rc, out = run_to_exit(NODES["command_player"], {}, params_files=[f], remap={"flap_sine_cmd": "x_sine"}, timeout=60)
    assert rc == 1 and "timed out after 0.3 s" in out and not fatal_lines(out), out

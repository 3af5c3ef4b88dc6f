"""Bad configuration (issue 7, item 2) against the real node binaries.

A malformed YAML file, a mistyped value, an unknown key and a value out of
range, each in a params file for the simulator, the loader and the analyzer:
the node exits with status 2 and one line on stderr naming the file, the key
and the reason, before anything runs (no log line: the node never started).
"""

import os
import subprocess

import pytest

# node -> (a declared float key with a lower bound, a valid line for another key)
NODES = {
    "simulator": ("kn", "n: 16"),
    "loader": ("period", "protocol: cyclic"),
    "analyzer": ("progress_period_s", "precursor.window: 2.0"),
}
# kind -> (body for key k, what stderr must name besides the file)
KINDS = {
    "malformed_yaml": (lambda k: f"{k}: [1.0, 2.0\n", ("not valid YAML", "near key `{k}`")),
    "mistyped_value": (lambda k: f"{k}: fast\n", ("parameter `{k}`", "expected float")),
    "unknown_key": (lambda k: f"{k}_typo: 1.0\n", ("parameter `{k}_typo`", "unknown parameter")),
    "out_of_range": (lambda k: f"{k}: -1.0\n", ("parameter `{k}`", "outside")),
}


@pytest.mark.parametrize("kind", list(KINDS))
@pytest.mark.parametrize("node", list(NODES))
def test_bad_params_file_exits_2_naming_file_key_reason(tmp_path, binaries, domain_id,
                                                        node, kind):
    key, good = NODES[node]
    body, wanted = KINDS[kind]
    f = tmp_path / f"{node}_{kind}.yaml"
    # A valid line first: the error must point at the bad key, not the first one.
    f.write_text(f"{node}:\n  ros__parameters:\n    {good}\n    " + body(key))
    res = subprocess.run([binaries[node], "--ros-args", "--params-file", str(f)],
                         env=dict(os.environ, ROS_DOMAIN_ID=str(domain_id)),
                         capture_output=True, text=True, timeout=30)
    assert res.returncode == 2, (res.returncode, res.stderr)
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"{node}: error: {f}:"), res.stderr
    for w in wanted:
        assert w.format(k=key) in lines[0], lines[0]


"""modbot fk / jacobian."""
import json

import pytest

from modbot_bringup.cli import main


def test_fk_json_in_degrees(capsys):
    assert main(["fk", "thesis_3dof", "0", "0", "0", "--deg", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["link"] == "tool0" and out["frame"] == "base_link"
    assert out["xyz"] == pytest.approx([0.336, 0.0, 0.427], abs=1e-12)


def test_fk_of_the_tcp_is_beyond_tool0(capsys):
    assert main(["fk", "thesis_3dof", "0", "0", "0", "--tip", "tcp", "--json"]) == 0
    x = json.loads(capsys.readouterr().out)["xyz"][0]
    assert x > 0.336 + 0.05                     # the gripper continues along the arm


def test_jacobian_reports_the_stretched_singularity(capsys):
    assert main(["jacobian", "thesis_3dof", "0", "0", "0", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["singular"] is True and out["det"] == pytest.approx(0.0, abs=1e-12)
    assert main(["jacobian", "thesis_3dof", "0.2", "0.6", "1.1", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["singular"] is False


@pytest.mark.parametrize("argv, message", [
    (["fk", "thesis_3dof", "0", "0"], "q has 2 values; 3 needed for joint1, joint2, joint3"),
    (["fk", "thesis_3dof", "0", "nan", "0"], "q[1] (joint2) is nan"),
    (["jacobian", "nope", "0"], "nope: no such configuration"),
])
def test_bad_arguments_exit_2_with_one_line(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1

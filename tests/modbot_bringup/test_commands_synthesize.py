"""``modbot synthesize``: the report, the written configuration and PNGs, and the user errors."""
import argparse
import json

import pytest
import yaml

from modbot_bringup import cli
from modbot_bringup.commands_synthesize import register
from modbot_description import ConfigError, load_config

TASK = {"name": "three_points",
        "targets": [{"name": "A", "position": [0.25, 0.10, 0.45]},
                    {"name": "B", "position": [0.05, -0.25, 0.35]},
                    {"name": "C", "position": [-0.15, 0.15, 0.60]}],
        "payload": {"mass": 0.2},
        "inventory": {"active": 3, "gripper": False, "mounts": ["top", "side"]}}


def run(argv):
    """Parse argv with the synthesize subcommand and run it (what modbot's main does)."""
    parser = argparse.ArgumentParser(prog="modbot")
    register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(argv)
    args.func(args)


def task_file(tmp_path, data=TASK, name="task.yaml"):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return str(path)


@pytest.fixture
def main_with_synthesize(monkeypatch):
    """modbot's main with the synthesize subcommand registered (as cli.py wires it)."""
    if "commands_synthesize" not in cli.COMMAND_MODULES:
        monkeypatch.setattr(cli, "COMMAND_MODULES", cli.COMMAND_MODULES + ("commands_synthesize",))
    return cli.main


def test_report_configuration_and_pngs(tmp_path, capsys):
    out, png = tmp_path / "arm.yaml", tmp_path / "png"
    run(["synthesize", task_file(tmp_path), "--top", "3", "-o", str(out), "--png", str(png), "--no-progress"])
    text = capsys.readouterr().out
    assert "task three_points: 3 target positions for tool0; payload 0.2 kg" in text
    assert "rank  modules  mount" in text and "best: " in text
    assert f"wrote {out}" in text and f"wrote 3 PNGs to {png}" in text
    config = load_config(str(out))                   # what `modbot describe arm.yaml` reads
    assert 1 <= config.dof <= 3 and config.mount in ("top", "side") and not config.gripper
    assert sorted(p.name for p in png.iterdir()) == ["three_points_A.png", "three_points_B.png", "three_points_C.png"]
    assert all(p.read_bytes()[:4] == b"\x89PNG" for p in png.iterdir())


def test_the_written_configuration_is_described(tmp_path, capsys, main_with_synthesize):
    out, urdf = tmp_path / "arm.yaml", tmp_path / "arm.urdf"
    assert main_with_synthesize(["synthesize", task_file(tmp_path), "-o", str(out), "--no-progress"]) == 0
    assert main_with_synthesize(["describe", str(out), "-o", str(urdf)]) == 0
    assert urdf.read_text().startswith('<?xml version="1.0"?>\n<robot name="three_points_synth">')


def test_json_report(tmp_path, capsys):
    run(["synthesize", task_file(tmp_path), "--json", "--top", "2", "--budget", "30"])
    out = json.loads(capsys.readouterr().out)
    assert out["solved"] and out["failure"] is None and 1 <= len(out["candidates"]) <= 2
    best = out["candidates"][0]
    assert best["rank"] == 1 and best["verified"] and best["worst_torque"] <= 6.0
    assert [t["name"] for t in best["targets"]] == ["A", "B", "C"]
    assert all(t["position_error"] <= 1e-3 for t in best["targets"])
    assert best["config"]["modules"][-1]["type"] == "active" and out["task"]["payload"]["mass"] == 0.2


def test_shipped_task_by_name(capsys):
    run(["synthesize", "recovery_4", "--json", "--top", "1"])
    out = json.loads(capsys.readouterr().out)
    assert out["solved"] and out["candidates"][0]["modules"] <= 4


def test_inventory_override_makes_the_task_unreachable(tmp_path, capsys):
    with pytest.raises(ValueError) as e:
        run(["synthesize", task_file(tmp_path), "--inventory", "1", "--json"])
    assert "\n" not in str(e.value) and "target" in str(e.value)
    out = json.loads(capsys.readouterr().out)             # the failed search's report comes first
    assert not out["solved"] and out["failure"] == str(e.value) and out["task"]["inventory"]["active"] == 1


def test_unreachable_target_is_one_line_and_exit_2(tmp_path, capsys, main_with_synthesize):
    data = dict(TASK, targets=TASK["targets"] + [{"name": "far_away", "position": [2.0, 0.0, 0.4]}])
    assert main_with_synthesize(["synthesize", task_file(tmp_path, data), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("modbot synthesize: target far_away is ")


def test_malformed_task_names_the_key(tmp_path, capsys, main_with_synthesize):
    data = dict(TASK, payload={"mass": "heavy"})
    with pytest.raises(ConfigError, match=r"payload\.mass: must be a number"):
        run(["synthesize", task_file(tmp_path, data)])
    assert main_with_synthesize(["synthesize", task_file(tmp_path, data)]) == 2
    assert "payload.mass" in capsys.readouterr().err


def test_bad_arguments(tmp_path):
    path = task_file(tmp_path)
    with pytest.raises(ValueError, match="--top"):
        run(["synthesize", path, "--top", "0"])
    with pytest.raises(ValueError, match="--budget"):
        run(["synthesize", path, "--budget", "0"])
    with pytest.raises(ConfigError, match="--inventory"):
        run(["synthesize", path, "--inventory", "0"])
    with pytest.raises(ConfigError, match="no such task file"):
        run(["synthesize", str(tmp_path / "missing.yaml")])


def test_progress_bar_on_request(tmp_path, capsys):
    run(["synthesize", task_file(tmp_path), "--progress", "--top", "1"])
    err = capsys.readouterr().err
    assert err.startswith("\r[") and "100%" in err and err.endswith("\n")

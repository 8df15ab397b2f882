import pytest

from ubotorch.experiments.cli import main


@pytest.mark.parametrize(
    "command, option",
    [
        (["grasp"], "--input-noise"),
        (["reproduce", "synthetic"], "--runs"),
        (["reproduce", "grasp"], "--objects"),
        (["reproduce", "report"], "usage"),
    ],
)
def test_every_command_has_its_own_help(command, option, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(command + ["--help"])
    assert exit_info.value.code == 0
    assert option in capsys.readouterr().out


def test_unknown_command_fails_cleanly(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["fly"])
    assert exit_info.value.code == 2
    assert "invalid choice" in capsys.readouterr().err

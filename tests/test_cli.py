"""The console script's handling of a malformed command line: one line and exit code 2."""

from pathlib import Path

import pytest

from coher_kit.cli import main

PUSH = str(Path(__file__).resolve().parents[1] / "curricula" / "push.yaml")


def run(argv, capsys) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as exc:
        main(argv)
    out, err = capsys.readouterr()
    return exc.value.code, out, err


@pytest.mark.parametrize("argv, message", [
    (["train", PUSH, "--bogus"], "error: coher-kit train: No such option: --bogus (see 'coher-kit train --help')"),
    (["trian"], "error: coher-kit: No such command 'trian'. Did you mean 'train'? (see 'coher-kit --help')"),
    (["train"], "error: coher-kit train: Missing argument 'FILE'. (see 'coher-kit train --help')"),
    (["validate", "--format", "xml", PUSH],
     "error: coher-kit validate: Invalid value for '--format': 'xml' is not one of 'text', 'json'. "
     "(see 'coher-kit validate --help')"),
])
def test_a_malformed_command_line_is_one_line_and_exit_code_2(argv, message, capsys):
    code, out, err = run(argv, capsys)
    assert code == 2 and out == ""
    assert err == message + "\n"


def test_a_value_of_the_wrong_type_names_the_option_on_one_line(capsys):
    code, _, err = run(["train", PUSH, "--seed", "x"], capsys)
    assert code == 2 and err.count("\n") == 1
    assert err.startswith("error: coher-kit train: Invalid value for '--seed': ")


def test_help_and_the_commands_own_outcomes_keep_their_exit_codes(capsys):
    code, out, err = run([], capsys)  # the bare command prints the help, as the parser did
    assert code == 2 and "Usage: coher-kit" in out and "train" in out
    code, out, _ = run(["validate", "--help"], capsys)
    assert code == 0 and "Usage: coher-kit validate" in out
    code, out, _ = run(["validate", "-q", PUSH], capsys)
    assert code == 0
    code, _, err = run(["train", PUSH, "--method", "foo"], capsys)
    assert code == 2 and err == ("error: coher-kit train: Invalid value for '--method': 'foo' is not one of 'coher', "
                                 "'her', 'hgg', 'cher'. (see 'coher-kit train --help')\n")

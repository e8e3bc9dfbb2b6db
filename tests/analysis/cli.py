"""The console script run in this process: (exit code, stdout, stderr)."""

from __future__ import annotations

import pytest

from coher_kit.cli import main


def run(capsys, *argv) -> tuple[int, str, str]:
    capsys.readouterr()
    with pytest.raises(SystemExit) as exc:
        main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return exc.value.code, out, err

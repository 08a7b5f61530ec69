"""Shared helpers of the command-line tests (not a test module)."""

from __future__ import annotations

from pathlib import Path

from drillctl.cli import main

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "estimate_example.csv"
"""The example recording shipped for ``drillctl estimate``."""


def cli_fails(capsys, argv: list[str], *needles: str) -> str:
    """Run the CLI, expect exit 2 and a one-line message containing every needle."""
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's own errors exit from parse_args
        code = exc.code
    out, err = capsys.readouterr()
    assert code == 2, (out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines[0]

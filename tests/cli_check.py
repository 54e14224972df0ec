"""The one check every bad-input test makes: the command exits 2 with one line naming the problem."""

from bench.cli import main


def refused(capsys, argv, *needles) -> str:
    """Run the CLI on `argv`; assert exit 2 and one `trajbench: error:` line holding every needle."""
    capsys.readouterr()
    assert main(argv) == 2, argv
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("trajbench: error:"), err
    for n in needles:
        assert n in err, err
    return err

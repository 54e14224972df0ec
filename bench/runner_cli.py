"""Sub-commands of the benchmark runner (filled in by the runner)."""


def add_commands(sub) -> None:
    pass


def dispatch(args) -> int:
    raise ValueError(f"unknown command {args.cmd}")

"""CLI subcommands, one module each (discovered by huauv_stack.cli)."""

"""Developer-facing tools behind subcommands: benchmark, interface-doc generation."""

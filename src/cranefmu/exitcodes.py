"""Exit codes of the ``cranefmu`` command line (the one place they are defined)."""

#: Success.
EXIT_OK = 0
#: A co-simulation (or a sweep variant the command needed) failed.
EXIT_SIM_FAILED = 1
#: Bad config, sweep file, option or usage (argparse also exits with 2).
EXIT_CONFIG = 2
#: Interrupted by Ctrl-C (128 + SIGINT).
EXIT_INTERRUPTED = 130

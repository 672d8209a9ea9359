"""Run by tests/test_warm.py through the warm launcher: prints what it sees, exits with its first argument."""

import os
import sys

if __name__ == "__main__":
    print(__name__, sys.argv[1:], os.environ.get("LEROBOT_ROMAN_WARM_TEST"))
    print("to stderr", file=sys.stderr)
    sys.exit(int(sys.argv[1]))

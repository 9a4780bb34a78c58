"""``python -m rcmbench``: the command line (how the isolated viewer starts itself)."""

from rcmbench.cli import main

main()

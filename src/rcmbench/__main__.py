"""``python -m rcmbench``: the command line (how the isolated viewer starts itself)."""

from rcmbench.cli import main

if __name__ == "__main__":  # importing the module (the registry-wide tests do) runs nothing
    main()

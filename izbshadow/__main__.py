"""``python -m izbshadow``: the izbshadow command line."""

from izbshadow.cli import main

if __name__ == "__main__":
    raise SystemExit(main())

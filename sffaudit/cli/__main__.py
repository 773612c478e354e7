"""`python -m sffaudit.cli`: the same as the `sffaudit` command."""

from sffaudit.cli import main

main()

"""``python -m auvid``: the same as the ``auvid`` command."""

from auvid.cli import main

main()

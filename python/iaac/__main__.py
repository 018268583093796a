"""``python -m iaac``: the ``iaac`` command line."""

from iaac.cli import main

raise SystemExit(main())

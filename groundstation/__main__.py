"""``python -m groundstation``: the command line."""

from groundstation.cli import main

raise SystemExit(main())

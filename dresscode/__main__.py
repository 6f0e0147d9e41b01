"""``python -m dresscode``: the ``dresscode`` command."""

from dresscode.cli import main

raise SystemExit(main())

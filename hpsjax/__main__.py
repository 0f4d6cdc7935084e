"""`python -m hpsjax` is the `hpsjax` command."""

from hpsjax.cli import main

raise SystemExit(main())

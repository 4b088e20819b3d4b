"""`python -m service.cli`: the `nbar` command line."""

from service.cli import main

raise SystemExit(main())

"""nbar service: the HTTP API and the `nbar` command line."""

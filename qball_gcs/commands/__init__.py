"""One module per `qball-gcs` sub-command: each adds its parser and returns an exit code."""

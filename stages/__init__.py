"""DVC stage commands: thin Typer apps over :mod:`prefpipe.pipeline`."""

"""The `deixis` command line."""

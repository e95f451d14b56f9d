"""Command-line tools for the bench and the vehicle."""

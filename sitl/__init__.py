"""The simulator. Its physics may be compiled (config/compiled.py): which form runs is
picked here, before any of its modules is imported."""
from config import compiled

compiled.install()

"""matplotlib for the ground scripts: pyplot on the headless Agg backend, and writing a figure."""
from __future__ import annotations


def pyplot():
    """matplotlib.pyplot on the Agg backend (PNG files, no display needed)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def save(fig, path, title: str, dpi: int) -> None:
    """Title the figure, lay it out, write it to ``path`` and free it."""
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    pyplot().close(fig)

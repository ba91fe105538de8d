"""The one way the agents make figures: matplotlib's object-oriented ``Figure`` API.

A :class:`matplotlib.figure.Figure` made directly is not registered with pyplot, needs no
backend switch (``matplotlib.use``) and is freed with its last reference, so figures made here
work the same in scripts, workers and notebooks, with a display or without one.

    fig, axes = subplots(1, 2, figsize=(8, 3))
    axes[0].plot(t, x)
    fig.savefig(path, dpi=120)
"""

from __future__ import annotations

from typing import Any


def figure(**kwargs: Any):
    """A new figure (``matplotlib.figure.Figure(**kwargs)``: figsize, dpi, layout, ...)."""
    from matplotlib.figure import Figure

    return Figure(**kwargs)


def subplots(nrows: int = 1, ncols: int = 1, *, figsize=None, **kwargs: Any):
    """``(fig, axes)`` as ``pyplot.subplots`` returns them, on a :func:`figure`."""
    fig = figure(figsize=figsize)
    return fig, fig.subplots(nrows, ncols, **kwargs)


def colormap(name: str):
    """A registered colormap by name (``matplotlib.colormaps[name]``)."""
    import matplotlib

    return matplotlib.colormaps[name]


__all__ = ["colormap", "figure", "subplots"]

"""mdwt: multi-density Woodcock tracking volume rendering, from numpy arrays or volume
files to pictures.

>>> import mdwt, numpy as np
>>> img = mdwt.render([np.ones((8, 8, 8), "f4")], spp=1)   # (512, 512, 4) float32
>>> img = mdwt.render("t1.nii.gz", tfs=["grayscale"], width=256, seed=1)
>>> mdwt.show(img)        # in a notebook: the picture, inline

``render(source, **settings)`` loads ``source`` exactly as ``mdwt render`` does (the
same scene, transfer functions, defaults and settings for the same options, so the same
seed gives the same pixels) and returns an ``(height, width, 4)`` float32 array of RGBA,
row 0 at the top, premultiplied as the EXR files of ``mdwt render`` hold it.
``Renderer(source, **settings)`` keeps the scene for progressive rendering and live
changes of camera, lights and transfer functions.

``source`` is a path (a glTF scene, a ``volume.json`` manifest or directory, or a
volume file: raw, NIfTI, NRRD, VTK, TIFF), a list of paths (the channels of one
volume), or numpy arrays indexed ``[z, y, x]`` (C order, the raw layout): one 3-D array
or a list of them (one per channel), or a 4-D array ``[channel, z, y, x]``. Arrays are
**borrowed, not copied**: the renderer reads the array's own memory, so do not write
into it while a ``Renderer`` that uses it exists (``copy=True`` renders from a private
copy instead). An array that is not C-contiguous, not in native byte order or not
aligned is copied once (``Renderer.channels`` tells which were).
"""

from __future__ import annotations

from typing import Any, Optional, Sequence, Tuple

import numpy as np

from ._errors import (
    Error,
    FileError,
    InputError,
    InternalError,
    NotFoundError,
    OutOfMemoryError,
    RenderError,
)
from ._mdwt import Renderer, __version__, colormaps, methods, read_exr, render, save, to_png

__all__ = [
    "render",
    "Renderer",
    "Image",
    "show",
    "to_png",
    "save",
    "read_exr",
    "colormaps",
    "methods",
    "Error",
    "InputError",
    "FileError",
    "NotFoundError",
    "RenderError",
    "OutOfMemoryError",
    "InternalError",
    "__version__",
]


class Image:
    """A rendered picture that shows itself in a notebook.

    It wraps an ``(height, width, 4)`` RGBA array (premultiplied, as ``render``
    returns it). Jupyter and IPython display it inline through ``_repr_png_``; numpy
    sees the array through ``__array__`` (``np.asarray(image)``).

    ``background`` is the colour it is shown over: black by default (the picture as an
    opaque PNG, as ``mdwt render --no-alpha`` writes it), or ``None`` to keep the alpha
    (a PNG with straight alpha, as ``mdwt render -o x.png`` writes it, which the
    notebook composites over its own page colour).
    """

    def __init__(
        self,
        rgba: Any,
        background: Optional[Tuple[float, float, float]] = (0.0, 0.0, 0.0),
    ) -> None:
        a = np.asarray(rgba, dtype=np.float32)
        if a.ndim != 3 or a.shape[2] != 4:
            raise InputError(f"image: an (height, width, 4) array is needed, got shape {a.shape}")
        self.rgba = a
        self.background = background

    @property
    def shape(self) -> Tuple[int, int, int]:
        """``(height, width, 4)``."""
        return self.rgba.shape  # type: ignore[return-value]

    def _shown(self) -> np.ndarray:
        if self.background is None:
            return self.rgba
        out = self.rgba.copy()
        bg = np.asarray(self.background, dtype=np.float32)
        out[..., :3] += (1.0 - out[..., 3:4]) * bg
        out[..., 3] = 1.0
        return out

    def _repr_png_(self) -> bytes:
        return to_png(self._shown(), alpha=self.background is None)

    def __array__(self, dtype: Any = None, copy: Optional[bool] = None) -> np.ndarray:
        if copy:
            return np.array(self.rgba, dtype=dtype, copy=True)
        return self.rgba if dtype is None else self.rgba.astype(dtype)

    def save(self, path: str) -> None:
        """Writes the picture as shown (``.png``) or as rendered (``.exr``)."""
        if str(path).lower().endswith(".exr"):
            save(self.rgba, path)
        else:
            save(self._shown(), path, alpha=self.background is None)

    def __repr__(self) -> str:
        h, w, _ = self.rgba.shape
        return f"mdwt.Image({w}x{h})"


def show(
    *images: Any,
    background: Optional[Tuple[float, float, float]] = (0.0, 0.0, 0.0),
    gap: int = 4,
) -> Image:
    """One or more pictures side by side, as an :class:`Image` that a notebook shows
    inline (make it the last expression of the cell, or ``display()`` it).

    Pictures of different heights are centred vertically; ``gap`` pixels of
    transparency separate them.
    """
    if not images:
        raise InputError("show: no image given")
    arrays = [np.asarray(i.rgba if isinstance(i, Image) else i, dtype=np.float32) for i in images]
    for a in arrays:
        if a.ndim != 3 or a.shape[2] != 4:
            raise InputError(f"show: an (height, width, 4) array is needed, got shape {a.shape}")
    if len(arrays) == 1:
        return Image(arrays[0], background)
    height = max(a.shape[0] for a in arrays)
    width = sum(a.shape[1] for a in arrays) + gap * (len(arrays) - 1)
    out = np.zeros((height, width, 4), np.float32)
    x = 0
    for a in arrays:
        y = (height - a.shape[0]) // 2
        out[y : y + a.shape[0], x : x + a.shape[1]] = a
        x += a.shape[1] + gap
    return Image(out, background)



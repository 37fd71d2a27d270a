"""Type stubs of the extension module ``mdwt._mdwt`` (re-exported by ``mdwt``)."""

from __future__ import annotations

import os
from typing import Any, Dict, List, Literal, Mapping, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

Vec3 = Union[Tuple[float, float, float], Sequence[float], npt.ArrayLike]
PathLike = Union[str, "os.PathLike[str]"]
#: A path or a list of paths; or arrays indexed ``[z, y, x]``: one 3-D array, a list of
#: them (one per channel), or a 4-D array ``[channel, z, y, x]``.
Source = Union[PathLike, Sequence[PathLike], npt.ArrayLike, Sequence[npt.ArrayLike]]
#: A TF file path, a colour-map name, or a dict (a ParaView export: a list) in the
#: native JSON form of SPEC section 2.
Tf = Union[PathLike, Mapping[str, Any], List[Any]]
#: ``(direction, intensity)``: the direction the light travels and a number (white) or an
#: RGB triple; or a direction alone (intensity 1).
LightSpec = Union[Tuple[Vec3, Union[float, Vec3]], Vec3]
#: ``(eye, target, up, fovy_degrees)``.
CameraSpec = Tuple[Vec3, Vec3, Vec3, float]
Rgba = npt.NDArray[np.float32]

def render(
    source: Source,
    *,
    spacing: Optional[Vec3] = ...,
    dims: Optional[Tuple[int, int, int]] = ...,
    dtype: Optional[Union[str, npt.DTypeLike]] = ...,
    tfs: Optional[Union[Tf, Sequence[Tf]]] = ...,
    macrocell: Optional[int] = ...,
    width: Optional[int] = ...,
    height: Optional[int] = ...,
    spp: Optional[int] = ...,
    method: Optional[str] = ...,
    seed: Optional[int] = ...,
    camera: Optional[CameraSpec] = ...,
    lights: Optional[Sequence[LightSpec]] = ...,
    ambient: Optional[float] = ...,
    shadows: Optional[bool] = ...,
    shadow_estimator: Optional[Literal["delta", "ratio"]] = ...,
    gradient_shading: Optional[bool] = ...,
    background: Optional[Vec3] = ...,
    exposure: Optional[Union[float, Literal["auto"]]] = ...,
    unit_distance: Optional[float] = ...,
    step: Optional[float] = ...,
    threads: Optional[int] = ...,
    aovs: Optional[Sequence[Literal["depth", "channel", "samples"]]] = ...,
    copy: Optional[bool] = ...,
    time_limit: Optional[float] = ...,
) -> Rgba:
    """Renders ``source`` and returns an ``(height, width, 4)`` float32 RGBA array, row 0
    at the top, premultiplied (the estimate over black, and alpha) as ``mdwt render -o
    x.exr`` writes it. The same source, settings and ``seed`` give the same pixels as
    the command line. See :class:`Renderer` for the settings."""

class Renderer:
    """A renderer that lives as long as its scene.

    ``Renderer(source, **settings)`` loads ``source`` exactly as ``mdwt render`` does
    and prepares it (macrocells and majorants), with the GIL released. The keyword
    settings mirror the flags of ``mdwt render``; ``None`` leaves one at its default:

    - ``spacing=(sx, sy, sz)``: voxel size, over the files' own (default 1, 1, 1).
    - ``dims=(x, y, z)``, ``dtype="uint16"``: the layout of raw files, over their names.
    - ``tfs=[tf, …]``: one transfer function per channel, in order: a TF file, a
      colour-map name (:func:`colormaps`) or a dict in the native JSON form; channels
      without one get distinct built-in maps.
    - ``macrocell=8``: macrocell edge in voxels, over a scene's own (default: the
      scene's, else chosen per volume).
    - ``width``, ``height``: image size (default 512 wide, the height from the camera's
      aspect; square without one).
    - ``spp=16``, ``method="1dda"`` (:func:`methods`), ``seed=0``.
    - ``camera=(eye, target, up, fovy_degrees)``: over the scene's (default: framing
      the scene from +z).
    - ``lights=[(direction, intensity), …]``: directional lights replacing the scene's
      (shadows on unless ``shadows=False``; not auto-exposed).
    - ``ambient=0.1``, ``shadows=True``, ``shadow_estimator="delta"`` or ``"ratio"``,
      ``gradient_shading=False``, ``background=(r, g, b)``, ``exposure=EV`` or
      ``"auto"``, ``unit_distance``, ``step`` (ray marchers), ``threads`` (default all
      cores), ``aovs=["depth", "channel", "samples"]`` (see :meth:`layers`).
    - ``copy=False``: with ``True``, arrays are copied instead of borrowed.
    - ``time_limit``: seconds after which :meth:`render` stops (at least one sample per
      pixel is taken).

    Arrays given as the source are borrowed: do not write into them while the renderer
    exists. Errors are :class:`mdwt.Error` subclasses (``ValueError``,
    ``FileNotFoundError``, ``MemoryError`` among their bases).
    """

    def __init__(self, source: Source, **settings: Any) -> None: ...
    def render(self, spp: Optional[int] = None, time_limit: Optional[float] = None) -> Rgba:
        """Accumulates samples until ``spp`` per pixel are done (default: the renderer's
        ``spp``) or ``time_limit`` seconds have passed, and returns the picture. The GIL
        is released; Ctrl-C stops the render within a few rounds of samples and raises
        ``KeyboardInterrupt`` (the samples done so far are kept)."""
    def render_pass(self, samples: int = 1) -> bool:
        """Adds ``samples`` samples to every pixel in one pass: ``True`` when it
        completed, ``False`` when :meth:`abort` stopped it. The GIL is released."""
    def abort(self) -> None:
        """Stops the pass in flight, from any thread, after its current sample round."""
    def image(self) -> Rgba:
        """The picture so far: a new ``(height, width, 4)`` float32 array."""
    def layers(self) -> Dict[str, npt.NDArray[np.float32]]:
        """The extra layers asked for with ``aovs=``: name → ``(height, width)``."""
    @property
    def samples_done(self) -> int:
        """Samples per pixel accumulated so far."""
    @property
    def spp(self) -> int:
        """Samples per pixel that :meth:`render` takes."""
    @property
    def width(self) -> int: ...
    @property
    def height(self) -> int: ...
    @property
    def method(self) -> str: ...
    @property
    def source(self) -> str:
        """What the scene was loaded from."""
    @property
    def warnings(self) -> List[str]:
        """Warnings from loading (approximated TFs, non-finite voxels, …)."""
    @property
    def channels(self) -> List[Dict[str, Any]]:
        """Per channel: ``instance``, ``name``, ``dtype``, ``shape`` (z, y, x),
        ``borrowed`` (the voxels are the caller's array itself) and ``address`` (of the
        first voxel, comparable with ``array.ctypes.data``)."""
    @property
    def stats(self) -> Dict[str, Any]:
        """Render statistics, as ``mdwt render --stats`` writes them, and
        ``macrocell_sizes``: the macrocell edge of each instance, given or chosen."""
    @property
    def bounds(self) -> Tuple[Tuple[float, float, float], Tuple[float, float, float]]: ...
    @property
    def camera(
        self,
    ) -> Tuple[
        Tuple[float, float, float],
        Tuple[float, float, float],
        Tuple[float, float, float],
        Optional[float],
    ]:
        """``(eye, target, up, fovy_degrees)`` of the camera in use (fovy ``None`` for an
        orthographic camera)."""
    def set_camera(self, eye: Vec3, target: Vec3, up: Vec3, fovy: float) -> None:
        """Looks from ``eye`` at ``target``; restarts accumulation."""
    def set_lights(self, lights: Sequence[LightSpec]) -> None:
        """Replaces the lights (``[]``: none, unshaded emission)."""
    def set_exposure(self, exposure: Optional[Union[float, Literal["auto"]]]) -> None: ...
    def set_ambient(self, ambient: float) -> None: ...
    def set_background(self, background: Vec3) -> None: ...
    def set_method(self, method: str) -> None: ...
    def set_shadows(self, shadows: bool) -> None: ...
    def set_shadow_estimator(self, estimator: Literal["delta", "ratio"]) -> None: ...
    def set_gradient_shading(self, on: bool) -> None: ...
    def resize(self, width: int, height: int) -> None: ...
    def reset(self) -> None:
        """Discards the samples accumulated so far."""
    def set_transfer_function(self, channel: int, tf: Tf, *, instance: int = 0) -> None:
        """Replaces one channel's transfer function; recomputes only that instance's
        majorants (no voxel is reread)."""
    def set_transfer_functions(self, tfs: Union[Tf, Sequence[Tf]], *, instance: int = 0) -> None:
        """Replaces an instance's transfer functions, one per channel in order."""
    def transfer_functions(self, instance: int = 0) -> List[Dict[str, Any]]:
        """The transfer functions in use, one dict per channel in the native JSON form."""

def to_png(image: npt.ArrayLike, alpha: bool = True) -> bytes:
    """PNG bytes as ``mdwt render`` writes ``.png`` files (straight alpha; without
    ``alpha`` the opaque RGB estimate)."""

def save(image: npt.ArrayLike, path: PathLike, alpha: bool = True) -> None:
    """Writes ``image`` to a ``.png`` or ``.exr`` file exactly as ``mdwt render`` does."""

def read_exr(path: PathLike) -> Rgba:
    """The RGBA of an EXR file as a ``(height, width, 4)`` float32 array."""

def colormaps() -> List[str]:
    """The names of the built-in colour maps."""

def methods() -> List[str]:
    """The names of the rendering methods."""

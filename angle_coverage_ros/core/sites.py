"""Sites that are not a uniform box: an importance map w(x, y) >= 0 over the target's x-y cells.

phi_j(t0) = initial_importance w(x_j, y_j) for every (z, th_h, th_v) at that x-y point
(docs/design.md section 7, "Weighted sites"). The map is either

- a `.npy` array of shape (nx, ny) = (len(VirtualField.xs), len(VirtualField.ys)), indexed
  [ix, iy] like every array over the target; or
- a grayscale PNG spanning the target's x-y extent, north up: pixel row 0 is the largest y,
  column 0 the smallest x, weight = value / 255 (16-bit: / 65535). Each cell takes the pixel
  that contains its centre (nearest pixel centre, no averaging), so an image of any size
  works and one of exactly nx x ny pixels maps pixel for pixel. RGB(A) images are accepted
  only when they are gray (R = G = B), opaque and of 8 bits; a colour image is refused
  rather than guessed at.
"""
from __future__ import annotations

import os
import time

import numpy as np

_cache: dict[tuple, np.ndarray] = {}
RACY_SECONDS = 2.0


class MapError(ValueError):
    """A map that cannot be used: `path` and why (core/parameters.py names the key)."""

    def __init__(self, path: str, why: str):
        super().__init__(f"{path}: {why}")
        self.path, self.why = path, why


def read_importance_map(path: str, shape: tuple[int, int]) -> np.ndarray:
    """The weights w of the map file at `path`, float (nx, ny) = shape, read-only; MapError
    when it is missing, unreadable, of the wrong shape, negative, not finite or all zero.

    Cached by (path, modification time, size, shape): the parameters are validated, and the
    map loaded, by every consumer of them. A file written in the last RACY_SECONDS is read
    again each time (its next change could keep the same modification time)."""
    return _load(path, shape)


def _fail(path: str, why: str):
    raise MapError(path, why)


def _load(path: str, shape: tuple[int, int]) -> np.ndarray:
    try:
        st = os.stat(path)
    except OSError as e:
        _fail(path, f"cannot be read: {e.strerror}")
    if not os.path.isfile(path):
        _fail(path, "is not a file")
    key = (path, st.st_mtime_ns, st.st_size, shape)
    w = _cache.get(key)
    if w is not None:
        return w
    ext = os.path.splitext(path)[1].lower()
    if ext == ".npy":
        w = _read_npy(path, shape)
    elif ext == ".png":
        w = _read_png(path, shape)
    else:
        _fail(path, f"unknown map format {ext or '(no extension)'!r}: must be a .npy array "
              "or a grayscale .png")
    if w.shape != shape:
        _wrong_shape(path, w.shape, shape)
    if not np.all(np.isfinite(w)):
        _fail(path, f"has {_count(~np.isfinite(w), 'non-finite value')} (NaN or inf): weights "
              "must be finite numbers >= 0")
    if np.any(w < 0):
        _fail(path, f"has {_count(w < 0, 'negative value')} (min {w.min():g}): weights "
              "must be >= 0")
    if not np.any(w > 0):
        _fail(path, "is zero everywhere: nothing to photograph")
    w.setflags(write=False)
    # A file changed within the file system's timestamp tick of its last write keeps its
    # mtime: cache only files written more than RACY_SECONDS ago, so a change is always seen.
    if time.time_ns() - st.st_mtime_ns > RACY_SECONDS * 1e9:
        if len(_cache) >= 8:        # a few maps at most (a process flies one site)
            _cache.pop(next(iter(_cache)))
        _cache[key] = w
    return w


def _wrong_shape(path: str, got: tuple, shape: tuple[int, int]):
    _fail(path, f"has shape {got}; the target's x-y cells need {shape} (len(xs), len(ys)), "
          "indexed [ix, iy]")


def _count(mask: np.ndarray, what: str) -> str:
    k = int(mask.sum())
    return f"{k} {what}" + ("" if k == 1 else "s")


def _read_npy(path: str, shape: tuple[int, int]) -> np.ndarray:
    """The array of a .npy file, its header read first: a wrong shape or a dtype that is
    not numbers is refused before any data is read (a header may claim terabytes)."""
    try:
        with open(path, "rb") as f:
            head = f.read(6)
            if head[:2] == b"PK":
                _fail(path, "is a .npz archive: save the map with numpy.save as a .npy array")
            if head != b"\x93NUMPY":
                _fail(path, "is not a .npy file (it lacks the .npy header): save the map with "
                      "numpy.save")
            f.seek(0)
            version = np.lib.format.read_magic(f)
            read_header = (np.lib.format.read_array_header_1_0 if version == (1, 0)
                           else np.lib.format.read_array_header_2_0)
            stored, _, dtype = read_header(f)
            if stored != shape:
                _wrong_shape(path, stored, shape)
            if dtype.kind not in "biuf":     # bool, int, unsigned, float (not complex, times)
                _fail(path, f"holds {dtype}: the weights must be real numbers (bool, integer "
                      "or float)")
            f.seek(0)
            a = np.load(f, allow_pickle=False)
    except MapError:
        raise
    except (OSError, ValueError, EOFError) as e:
        _fail(path, f"is not a readable .npy array: {e}")
    return np.array(a, dtype=float)


def _read_png(path: str, shape: tuple[int, int]) -> np.ndarray:
    from PIL import Image       # matplotlib's own image reader; installed with it
    try:
        with Image.open(path) as im:
            if im.format != "PNG":
                _fail(path, f"holds {im.format} data, not PNG: save the map as a grayscale PNG")
            with open(path, "rb") as f:
                ihdr = f.read(26)       # signature, IHDR length and type, size, depth, colour type
            if ihdr[24] == 16 and ihdr[25] in (2, 4, 6):
                # Pillow reads 16-bit RGB, gray+alpha and RGBA as 8 bits: the weights would lose bits
                _fail(path, "is a 16-bit PNG with colour or alpha channels: save it as 16-bit "
                      "grayscale without alpha, or as 8 bits")
            im.load()
            mode = im.mode
            if mode in ("1", "P", "LA", "PA"):
                im = im.convert("RGBA" if mode != "1" else "L")
            a = np.asarray(im)
            mode = im.mode
    except MapError:
        raise
    except Image.DecompressionBombError as e:
        _fail(path, f"is too large to read: {e}")
    except (OSError, ValueError, SyntaxError) as e:
        _fail(path, f"is not a readable PNG: {e}")
    if mode == "L":
        full = 255.0
    elif mode.startswith("I;16") or mode == "I":
        full = 65535.0
    elif mode in ("RGB", "RGBA"):
        full = 255.0
        if mode == "RGBA" and np.any(a[..., 3] != 255):
            _fail(path, "has transparent pixels: draw the map opaque (weight 0 is black)")
        if np.any(a[..., 0] != a[..., 1]) or np.any(a[..., 0] != a[..., 2]):
            _fail(path, "is a colour image: the map must be grayscale (R = G = B), value / "
                  "255 is the weight")
        a = a[..., 0]
    else:
        _fail(path, f"has PNG mode {mode!r}: must be grayscale (8 or 16 bit)")
    return _resample(np.asarray(a, dtype=float) / full, shape)


def _resample(img: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """An image (rows from the largest y down, columns from the smallest x) onto (nx, ny)
    cells indexed [ix, iy]: each cell takes the pixel containing its centre."""
    rows, cols = img.shape
    nx, ny = shape
    col = np.floor((np.arange(nx) + 0.5) * cols / nx).astype(int)
    row = rows - 1 - np.floor((np.arange(ny) + 0.5) * rows / ny).astype(int)
    return img[row[None, :], col[:, None]]

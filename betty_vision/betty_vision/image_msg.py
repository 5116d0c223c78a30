"""sensor_msgs/Image <-> numpy, written once (there is no cv_bridge on PyPI).

Message-type agnostic and free of rclpy: functions take the plain fields of a
sensor_msgs/Image (height, width, encoding, is_bigendian, step, data) or any object that
has those attributes (duck typing), so the nodes, the twin and the `betty` command share one
conversion.

    array = image_msg.to_array(msg)              # (H, W) or (H, W, C), dtype per encoding
    gray = image_msg.to_gray8(msg)               # (H, W) uint8, for detection and edges
    fields = image_msg.from_array(array, 'bgr8') # dict of the six fields
    image_msg.fill_message(msg, array, 'mono8')  # sets the fields on a message object

`step` (bytes per row, may include padding) and `is_bigendian` are honoured in both
directions. Anything malformed raises `ImageMessageError` (a ValueError) naming the value.
"""
from __future__ import annotations

import array as _array
from typing import Any

import numpy as np


class ImageMessageError(ValueError):
    """An image message (or array) that cannot be converted: the text names the bad value."""


# encoding -> (numpy dtype without byte order, channels, channel order for colour)
ENCODINGS = {
    'mono8': ('u1', 1, None),
    'mono16': ('u2', 1, None),
    'bgr8': ('u1', 3, 'bgr'),
    'rgb8': ('u1', 3, 'rgb'),
    'bgra8': ('u1', 4, 'bgra'),
    'rgba8': ('u1', 4, 'rgba'),
    'bgr16': ('u2', 3, 'bgr'),
    'rgb16': ('u2', 3, 'rgb'),
    'bgra16': ('u2', 4, 'bgra'),
    'rgba16': ('u2', 4, 'rgba'),
    '8UC1': ('u1', 1, None),
    '8UC3': ('u1', 3, 'bgr'),
    '8UC4': ('u1', 4, 'bgra'),
    '16UC1': ('u2', 1, None),
    '32FC1': ('f4', 1, None),
}


def encoding_info(encoding: str) -> tuple:
    """encoding -> (dtype string, channels, colour order or None); unknown -> error."""
    try:
        return ENCODINGS[encoding]
    except (KeyError, TypeError):
        raise ImageMessageError(
            f'unknown image encoding {encoding!r}; supported: {sorted(ENCODINGS)}') from None


def _dtype(encoding: str, is_bigendian) -> np.dtype:
    base, _, _ = encoding_info(encoding)
    order = '>' if is_bigendian else '<'
    return np.dtype(order + base) if base != 'u1' else np.dtype('u1')


def fields_to_array(height: int, width: int, encoding: str, step: int, data,
                    is_bigendian: int = 0, copy: bool = True) -> np.ndarray:
    """Plain Image fields -> (H, W) or (H, W, C) array in native byte order.

    data: bytes, bytearray, array.array('B'), memoryview or a uint8 numpy array.
    Raises ImageMessageError if the sizes do not fit (data shorter than step x height,
    step shorter than width x channels x bytes per channel) or the encoding is unknown.
    """
    _, channels, _ = encoding_info(encoding)
    dtype = _dtype(encoding, is_bigendian)
    for name, value in (('height', height), ('width', width), ('step', step)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
            raise ImageMessageError(f'image {name} must be a non-negative integer, got {value!r}')
    height, width, step = int(height), int(width), int(step)
    row_bytes = width * channels * dtype.itemsize
    if step < row_bytes:
        raise ImageMessageError(
            f'image step {step} is shorter than width x channels x bytes = {width} x '
            f'{channels} x {dtype.itemsize} = {row_bytes} for encoding {encoding!r}')
    try:
        buf = np.frombuffer(data, dtype=np.uint8)
    except (TypeError, ValueError) as exc:
        raise ImageMessageError(f'image data is not a byte buffer ({type(data).__name__}): '
                                f'{exc}') from None
    if buf.size < step * height:
        raise ImageMessageError(
            f'image data has {buf.size} bytes, fewer than step x height = {step} x {height} '
            f'= {step * height} ({encoding!r}, {width}x{height})')
    rows = buf[:step * height].reshape(height, step)[:, :row_bytes]
    out = np.ascontiguousarray(rows).view(dtype)
    out = out.reshape((height, width, channels) if channels > 1 else (height, width))
    if out.dtype.byteorder not in ('=', '|'):
        out = out.astype(out.dtype.newbyteorder('='))  # a native copy
    elif copy:
        out = out.copy()
    return out


def to_array(msg: Any, copy: bool = True) -> np.ndarray:
    """A sensor_msgs/Image (or any object with its six fields) -> numpy array."""
    try:
        fields = (msg.height, msg.width, msg.encoding, msg.step, msg.data)
    except AttributeError as exc:
        raise ImageMessageError(f'not an image message: {exc}') from None
    return fields_to_array(*fields, is_bigendian=getattr(msg, 'is_bigendian', 0), copy=copy)


def from_array(image: np.ndarray, encoding: str, is_bigendian: int = 0,
               step: int | None = None) -> dict:
    """(H, W) or (H, W, C) array -> dict(height, width, encoding, is_bigendian, step, data).

    The array must match the encoding's channel count; its values are cast to the encoding's
    dtype only if they fit exactly (integers in range), else ImageMessageError. `step` may
    be larger than the packed row (rows are padded with zeros). data is bytes.
    """
    _, channels, _ = encoding_info(encoding)
    dtype = _dtype(encoding, is_bigendian)
    image = np.asarray(image)
    if image.ndim == 3 and image.shape[2] == 1 and channels == 1:
        image = image[:, :, 0]
    expected = 2 if channels == 1 else 3
    if image.ndim != expected or (channels > 1 and image.shape[2] != channels):
        raise ImageMessageError(
            f'array of shape {image.shape} does not fit encoding {encoding!r} '
            f'({channels} channel{"s" if channels > 1 else ""})')
    if image.dtype != dtype.newbyteorder('='):
        if dtype.kind in 'ui':
            info = np.iinfo(dtype)
            if image.dtype.kind == 'b':
                image = image.astype(np.uint8)
            if image.dtype.kind not in 'ui' or image.size and (
                    image.min() < info.min or image.max() > info.max):
                raise ImageMessageError(
                    f'array of dtype {image.dtype} (range {image.min() if image.size else 0}..'
                    f'{image.max() if image.size else 0}) does not fit encoding {encoding!r} '
                    f'({dtype.name})')
    height, width = image.shape[:2]
    packed = np.ascontiguousarray(image, dtype=dtype)
    row_bytes = width * channels * dtype.itemsize
    step = row_bytes if step is None else int(step)
    if step < row_bytes:
        raise ImageMessageError(f'step {step} is shorter than the packed row ({row_bytes} bytes)')
    rows = packed.view(np.uint8).reshape(height, row_bytes)
    if step > row_bytes:
        padded = np.zeros((height, step), np.uint8)
        padded[:, :row_bytes] = rows
        rows = padded
    return {'height': int(height), 'width': int(width), 'encoding': encoding,
            'is_bigendian': 1 if is_bigendian else 0, 'step': int(step),
            'data': rows.tobytes()}


def fill_message(msg: Any, image: np.ndarray, encoding: str, is_bigendian: int = 0) -> Any:
    """Set the six Image fields of `msg` from an array (data as array.array('B')); -> msg."""
    fields = from_array(image, encoding, is_bigendian)
    msg.height = fields['height']
    msg.width = fields['width']
    msg.encoding = fields['encoding']
    msg.is_bigendian = fields['is_bigendian']
    msg.step = fields['step']
    msg.data = _array.array('B', fields['data'])
    return msg


def _to_uint8(values: np.ndarray) -> np.ndarray:
    if values.dtype == np.uint8:
        return values
    if values.dtype.kind == 'u':
        return (values >> (8 * values.dtype.itemsize - 8)).astype(np.uint8)
    finite = np.nan_to_num(values.astype(np.float64), nan=0.0, posinf=0.0, neginf=0.0)
    lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 0.0)
    if hi <= lo:
        return np.zeros(values.shape, np.uint8)
    return np.round((finite - lo) * (255.0 / (hi - lo))).astype(np.uint8)


def array_to_bgr8(image: np.ndarray, encoding: str) -> np.ndarray:
    """Decoded array of `encoding` -> (H, W, 3) uint8 BGR (16-bit keeps the high byte)."""
    _, channels, order = encoding_info(encoding)
    image = _to_uint8(np.asarray(image))
    if channels == 1:
        return np.repeat(image[:, :, None], 3, axis=2)
    if order.startswith('rgb'):
        return np.ascontiguousarray(image[:, :, 2::-1])
    return np.ascontiguousarray(image[:, :, :3])


def array_to_gray8(image: np.ndarray, encoding: str) -> np.ndarray:
    """Decoded array of `encoding` -> (H, W) uint8 luminance (ITU-R 601, as OpenCV)."""
    _, channels, _ = encoding_info(encoding)
    if channels == 1:
        return _to_uint8(np.asarray(image))
    bgr = array_to_bgr8(image, encoding).astype(np.float32)
    gray = 0.114 * bgr[:, :, 0] + 0.587 * bgr[:, :, 1] + 0.299 * bgr[:, :, 2]
    return np.clip(np.round(gray), 0, 255).astype(np.uint8)


def to_bgr8(msg: Any) -> np.ndarray:
    """Image message -> (H, W, 3) uint8 BGR."""
    return array_to_bgr8(to_array(msg, copy=False), msg.encoding)


def to_gray8(msg: Any) -> np.ndarray:
    """Image message -> (H, W) uint8 grey."""
    return array_to_gray8(to_array(msg, copy=False), msg.encoding)

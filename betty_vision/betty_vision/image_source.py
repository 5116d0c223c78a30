"""Image sources for image_publisher: a file, a folder of images, or a webcam index. Pure.

    source = open_source('photo.jpg' | 'photos/' | '0' | '')   # '' = the bundled face photo
    name, bgr = source.read()          # (H, W, 3) uint8 BGR; SourceError when it cannot
    source.close()

A file yields the same image every time; a folder cycles through its images in name order;
a webcam index (a non-negative integer, as text) reads OpenCV VideoCapture frames.
"""
from __future__ import annotations

import pathlib

import cv2
import numpy as np

from betty_vision import data

IMAGE_SUFFIXES = ('.png', '.jpg', '.jpeg', '.bmp', '.tif', '.tiff', '.webp', '.pgm', '.ppm')


class SourceError(RuntimeError):
    """An image source that cannot be opened or read; the text names it."""


def read_image(path) -> np.ndarray:
    """An image file -> (H, W, 3) uint8 BGR; SourceError if missing or not an image."""
    path = pathlib.Path(path)
    if not path.is_file():
        raise SourceError(f'no image file {str(path)!r}')
    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if image is None:
        raise SourceError(f'{str(path)!r} is not an image OpenCV can decode')
    return image


class FileSource:
    kind = 'file'

    def __init__(self, path):
        self.path = pathlib.Path(path)
        self.image = read_image(self.path)

    def read(self):
        return self.path.name, self.image

    def close(self):
        pass


class FolderSource:
    kind = 'folder'

    def __init__(self, path):
        self.path = pathlib.Path(path)
        self.files = sorted(p for p in self.path.iterdir()
                            if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES)
        if not self.files:
            raise SourceError(f'folder {str(self.path)!r} holds no image '
                              f'({", ".join(IMAGE_SUFFIXES)})')
        self.index = 0

    def read(self):
        path = self.files[self.index % len(self.files)]
        self.index += 1
        return path.name, read_image(path)

    def close(self):
        pass


class CameraSource:
    kind = 'camera'

    def __init__(self, index: int):
        self.index = index
        self.capture = cv2.VideoCapture(index)
        if not self.capture.isOpened():
            self.capture.release()
            raise SourceError(f'cannot open webcam {index} (cv2.VideoCapture({index}))')

    def read(self):
        ok, frame = self.capture.read()
        if not ok or frame is None:
            raise SourceError(f'webcam {self.index} returned no frame')
        return f'camera{self.index}', frame

    def close(self):
        self.capture.release()


def open_source(spec: str):
    """'' -> the bundled face photo; digits -> webcam; folder -> FolderSource; else file."""
    spec = str(spec).strip()
    if spec == '':
        return FileSource(data.path(data.DEFAULT_FACE))
    if spec.isdigit():
        return CameraSource(int(spec))
    path = pathlib.Path(spec).expanduser()
    if path.is_dir():
        return FolderSource(path)
    if not path.exists():
        raise SourceError(f'source {spec!r} is neither an image file, a folder nor a webcam '
                          'index')
    return FileSource(path)

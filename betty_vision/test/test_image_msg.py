"""image_msg: both directions for every encoding, step padding, byte order, malformed input."""
import array

from hypothesis import given
from hypothesis import settings
from hypothesis import strategies as st
import numpy as np
import pytest
from sensor_msgs.msg import Image

from betty_vision import image_msg


class Fields:
    """A plain object with the six Image fields (duck typing)."""

    def __init__(self, **kw):
        self.__dict__.update(kw)


def sample(encoding, height=5, width=7, seed=0):
    dtype, channels, _ = image_msg.ENCODINGS[encoding]
    rng = np.random.default_rng(seed)
    shape = (height, width) if channels == 1 else (height, width, channels)
    if dtype == 'f4':
        return rng.normal(size=shape).astype(np.float32)
    hi = 256 if dtype == 'u1' else 65536
    return rng.integers(0, hi, size=shape).astype(np.dtype(dtype))


@pytest.mark.parametrize('encoding', sorted(image_msg.ENCODINGS))
@pytest.mark.parametrize('bigendian', [0, 1])
@pytest.mark.parametrize('pad', [0, 3])
def test_round_trip_every_encoding(encoding, bigendian, pad):
    image = sample(encoding)
    row = image[0].nbytes
    fields = image_msg.from_array(image, encoding, is_bigendian=bigendian, step=row + pad)
    assert fields['step'] == row + pad and len(fields['data']) == (row + pad) * 5
    back = image_msg.fields_to_array(fields['height'], fields['width'], fields['encoding'],
                                     fields['step'], fields['data'], fields['is_bigendian'])
    np.testing.assert_array_equal(back, image)
    assert back.dtype.isnative


def test_big_endian_bytes_are_big_endian():
    fields = image_msg.from_array(np.array([[0x0102]], np.uint16), 'mono16', is_bigendian=1)
    assert fields['data'] == b'\x01\x02'
    fields = image_msg.from_array(np.array([[0x0102]], np.uint16), 'mono16', is_bigendian=0)
    assert fields['data'] == b'\x02\x01'


def test_padded_rows_are_skipped():
    # 2 x 2 mono8 with step 4: the two padding bytes of each row must not leak in
    data = bytes([1, 2, 99, 99, 3, 4, 99, 99])
    out = image_msg.fields_to_array(2, 2, 'mono8', 4, data)
    np.testing.assert_array_equal(out, [[1, 2], [3, 4]])


def test_real_message_round_trip_and_duck_typing():
    image = sample('bgr8', 4, 6)
    msg = image_msg.fill_message(Image(), image, 'bgr8')
    assert isinstance(msg.data, array.array)
    np.testing.assert_array_equal(image_msg.to_array(msg), image)
    duck = Fields(height=msg.height, width=msg.width, encoding=msg.encoding,
                  is_bigendian=msg.is_bigendian, step=msg.step, data=bytes(msg.data))
    np.testing.assert_array_equal(image_msg.to_array(duck), image)


def test_colour_orders_give_the_same_grey():
    bgr = sample('bgr8', 6, 6, seed=3)
    rgb = np.ascontiguousarray(bgr[:, :, ::-1])
    bgra = np.dstack([bgr, np.full((6, 6), 255, np.uint8)])
    grey_bgr = image_msg.array_to_gray8(bgr, 'bgr8')
    np.testing.assert_array_equal(image_msg.array_to_gray8(rgb, 'rgb8'), grey_bgr)
    np.testing.assert_array_equal(image_msg.array_to_gray8(bgra, 'bgra8'), grey_bgr)
    np.testing.assert_array_equal(image_msg.array_to_bgr8(rgb, 'rgb8'), bgr)
    import cv2
    assert np.max(np.abs(grey_bgr.astype(int) - cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY))) <= 1


def test_mono16_to_grey_keeps_high_byte():
    out = image_msg.array_to_gray8(np.array([[0, 0x1234, 0xFFFF]], np.uint16), 'mono16')
    np.testing.assert_array_equal(out, [[0, 0x12, 0xFF]])


def test_data_shorter_than_step_times_height_is_rejected():
    with pytest.raises(image_msg.ImageMessageError, match='fewer than step x height'):
        image_msg.fields_to_array(4, 4, 'mono8', 4, bytes(15))


def test_unknown_encoding_is_rejected():
    with pytest.raises(image_msg.ImageMessageError, match="unknown image encoding 'yuv422'"):
        image_msg.fields_to_array(2, 2, 'yuv422', 4, bytes(8))


def test_step_shorter_than_row_is_rejected():
    with pytest.raises(image_msg.ImageMessageError, match='step 5 is shorter'):
        image_msg.fields_to_array(2, 2, 'bgr8', 5, bytes(12))


def test_not_a_message_is_rejected():
    with pytest.raises(image_msg.ImageMessageError, match='not an image message'):
        image_msg.to_array(object())


def test_array_that_does_not_fit_the_encoding_is_rejected():
    with pytest.raises(image_msg.ImageMessageError, match='does not fit encoding'):
        image_msg.from_array(np.zeros((2, 2), np.uint8), 'bgr8')
    with pytest.raises(image_msg.ImageMessageError, match='does not fit encoding'):
        image_msg.from_array(np.full((2, 2), 300, np.int32), 'mono8')


def test_error_is_a_value_error():
    assert issubclass(image_msg.ImageMessageError, ValueError)


@settings(max_examples=60, deadline=None)
@given(encoding=st.sampled_from(sorted(image_msg.ENCODINGS)), height=st.integers(0, 9),
       width=st.integers(0, 9), pad=st.integers(0, 7), bigendian=st.booleans(),
       seed=st.integers(0, 2 ** 16))
def test_round_trip_property(encoding, height, width, pad, bigendian, seed):
    image = sample(encoding, height, width, seed)
    row = width * image.itemsize * (image.shape[2] if image.ndim == 3 else 1)
    fields = image_msg.from_array(image, encoding, is_bigendian=int(bigendian), step=row + pad)
    back = image_msg.fields_to_array(fields['height'], fields['width'], encoding,
                                     fields['step'], fields['data'] + b'\x00' * 3,
                                     fields['is_bigendian'])
    np.testing.assert_array_equal(back, image)

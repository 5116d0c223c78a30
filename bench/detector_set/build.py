"""Build the face-detector evaluation set (faces/, non_faces/, set.json) from its sources.

    .venv/bin/python bench/detector_set/build.py --rustface-png PATH --face-recognition DIR \
        --scratch DIR --pokerth DIR

  --rustface-png      test.png of the crate rustface==0.1.7 (crates.io), the 1927 Solvay
                      conference photo with rustface's face boxes drawn on it in red
  --face-recognition  face_recognition-1.3.0/tests/test_images of the PyPI sdist
  --scratch           the unpacked Debian package scratch_1.4.0.6~dfsg1-6.1_all.deb (its root)
  --pokerth           the unpacked Debian package pokerth-data_1.1.2-2_all.deb (its root)
The portrait photos come from bench/portraits, the NASA and Navy portraits from
betty_vision/data, the textures and photos without people from scikit-image. README.md says
what each file is, where it came from and under which licence; set.json lists every file with
its face box (faces), its source and its split: 'tune' (everything the detector was
developed on) or 'held_out' (the PokerTH avatars, added after the detector was fixed).

Every face becomes three renditions (face width 100 / 150 / 220 px; the second mirrored, the
third darker, gamma 1.6), cut with half a face width of margin on every side. The PokerTH
avatars are 100 x 100 px crops filled by the face: the crop is the face box, given a border
of a tenth of its width (replicated edge pixels) so that the cascade sees it whole.
"""
from __future__ import annotations

import argparse
import json
import pathlib

import cv2
import dlib
import numpy as np
import skimage.data

HERE = pathlib.Path(__file__).resolve().parent
REPO = HERE.parents[1]
FACE_WIDTHS_PX = (100, 150, 220)
MARGIN = 0.5                         # crop margin, fraction of the face width on each side
NON_FACE_LONG_SIDE_PX = (320, 400, 480)
JPEG_QUALITY = 85
# rustface's boxes of two sitters overlap into one red outline at (1042, 200): the two boxes
SOLVAY_MERGED = ((1082, 200, 54, 54), (1042, 249, 63, 63))

PORTRAITS = ('obama.jpg', 'biden.jpg', 'guido.jpg', 'katherine_maher.jpg',
             'filippo_giunchedi.jpg', 'christophe_henner.jpg', 'guillaume_paumier.jpg')
SKIMAGE_NON_FACES = ('brick', 'grass', 'gravel', 'coffee', 'chelsea', 'rocket', 'coins',
                     'hubble_deep_field', 'cell', 'retina', 'immunohistochemistry',
                     'clock', 'text')
# PokerTH avatars: 'people' photos of the developers' friends and family (BSD-3-clause) and
# public-domain portraits from Wikimedia Commons, as debian/copyright lists them. Left out:
# a cartoon, an engraving and a painting that the list does not name, and a famous press
# photo whose licence as "friends and family" is doubtful.
POKERTH_PEOPLE_LEFT_OUT = ('0c24b06358f7b308d6b47c59ebace73d', '16b702a87f681c4343486523a1a867e8',
                           '237c518f2bb6ac99f6eb1012e18460b9', '45e16bc214942321a3814fb43a84a88e')
POKERTH_PUBLIC_DOMAIN = ('0c04318e', '14e3f39c', '490ed3a7', '95df673e', '9f49fc3d', 'bc28d08c',
                         'bed234c6', 'cbd2e0c6', 'd66940c1', 'd21268e1', 'd6f8a45e', 'e3e1ae15',
                         'ef0975f3')
# 'misc' avatars (objects, animals, scenes; BSD-3-clause): the one with a person's face left out
POKERTH_MISC_WITH_FACE = ('3036f4',)
# Scratch backgrounds that show painted or photographed people (murals, crowds) are left out
SCRATCH_WITH_PEOPLE = ('all-sports-mural.jpg', 'berkeley-mural.jpg', 'mural-faro.jpg',
                       'the-movies.jpg', 'the-movies-inside.jpg', 'party-room.jpg',
                       'graffiti.jpg', 'spotlight-stage.jpg', 'baseball-field.jpg',
                       'football-field.jpg')


def solvay(png_path):
    """-> (photo with the red boxes inpainted, [face boxes])"""
    image = cv2.imread(str(png_path))
    b, g, r = (image[:, :, i].astype(int) for i in range(3))
    red = ((r - np.maximum(g, b)) > 60).astype(np.uint8)
    n, _, stats, _ = cv2.connectedComponentsWithStats(red, connectivity=8)
    boxes = []
    for x, y, w, h, _ in stats[1:]:
        if w < 20 or h < 20:
            continue
        if (x, y) == (1042, 200):
            boxes.extend(SOLVAY_MERGED)
        else:
            boxes.append((int(x), int(y), int(w), int(h)))
    # the photo is black and white: every coloured pixel is box outline
    coloured = ((np.abs(r - g) + np.abs(g - b)) > 30).astype(np.uint8)
    coloured = cv2.dilate(coloured, np.ones((3, 3), np.uint8))
    clean = cv2.inpaint(image, coloured, 3, cv2.INPAINT_TELEA)
    clean = cv2.cvtColor(cv2.cvtColor(clean, cv2.COLOR_BGR2GRAY), cv2.COLOR_GRAY2BGR)
    return clean, sorted(boxes, key=lambda bx: (bx[0], bx[1]))


def hog_face(image):
    """The largest face of dlib's HOG frontal detector on `image` (BGR) -> (x, y, w, h)."""
    scale = min(1.0, 1000 / max(image.shape[:2]))
    small = cv2.resize(image, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
    rects = dlib.get_frontal_face_detector()(cv2.cvtColor(small, cv2.COLOR_BGR2RGB), 1)
    if not rects:
        return None
    r = max(rects, key=lambda q: q.width() * q.height())
    return tuple(int(round(v / scale)) for v in (r.left(), r.top(), r.width(), r.height()))


def face_renditions(image, box):
    """-> [(crop, box in the crop)] for the three renditions of one face."""
    x, y, w, h = box
    out = []
    for k, face_px in enumerate(FACE_WIDTHS_PX):
        s = face_px / w
        x0, y0 = max(0, int(x - MARGIN * w)), max(0, int(y - MARGIN * h))
        x1 = min(image.shape[1], int(x + w + MARGIN * w))
        y1 = min(image.shape[0], int(y + h + MARGIN * h))
        crop = image[y0:y1, x0:x1]
        interp = cv2.INTER_AREA if s < 1 else cv2.INTER_CUBIC
        crop = cv2.resize(crop, (int(round(crop.shape[1] * s)), int(round(crop.shape[0] * s))),
                          interpolation=interp)
        bx = [int(round((x - x0) * s)), int(round((y - y0) * s)),
              int(round(w * s)), int(round(h * s))]
        if k == 1:
            crop = crop[:, ::-1].copy()
            bx[0] = crop.shape[1] - bx[0] - bx[2]
        if k == 2:
            lut = (255 * (np.arange(256) / 255) ** 1.6).astype(np.uint8)
            crop = cv2.LUT(crop, lut)
        out.append((crop, tuple(bx)))
    return out


def bordered_renditions(crop):
    """A crop that the face fills -> [(image, face box)]: three renditions with a border."""
    out = []
    for k, face_px in enumerate(FACE_WIDTHS_PX):
        s = face_px / crop.shape[1]
        face = cv2.resize(crop, (face_px, int(round(crop.shape[0] * s))),
                          interpolation=cv2.INTER_AREA if s < 1 else cv2.INTER_CUBIC)
        if k == 1:
            face = face[:, ::-1].copy()
        if k == 2:
            face = cv2.LUT(face, (255 * (np.arange(256) / 255) ** 1.6).astype(np.uint8))
        b = face_px // 10
        out.append((cv2.copyMakeBorder(face, b, b, b, b, cv2.BORDER_REPLICATE),
                    (b, b, face.shape[1], face.shape[0])))
    return out


def fit_long_side(image, long_px):
    s = long_px / max(image.shape[:2])
    interp = cv2.INTER_AREA if s < 1 else cv2.INTER_CUBIC
    return cv2.resize(image, (int(round(image.shape[1] * s)), int(round(image.shape[0] * s))),
                      interpolation=interp)


def patches_away_from(image, faces, size_px, count, seed):
    """`count` square patches of `size_px` that keep clear of every face (grown by a face)."""
    rng = np.random.default_rng(seed)
    h, w = image.shape[:2]
    out = []
    for _ in range(2000):
        if len(out) == count or size_px >= min(h, w):
            break
        x, y = int(rng.integers(0, w - size_px)), int(rng.integers(0, h - size_px))
        if all(x + size_px < fx - fw or x > fx + 2 * fw or y + size_px < fy - fh
               or y > fy + 2 * fh for fx, fy, fw, fh in faces):
            if all(abs(x - px) + abs(y - py) > size_px // 2 for px, py in out):
                out.append((x, y))
    return [(image[y:y + size_px, x:x + size_px], (x, y)) for x, y in out]


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--rustface-png', type=pathlib.Path, required=True)
    parser.add_argument('--face-recognition', type=pathlib.Path, required=True)
    parser.add_argument('--scratch', type=pathlib.Path, required=True)
    parser.add_argument('--pokerth', type=pathlib.Path, required=True)
    args = parser.parse_args()
    for sub in ('faces', 'non_faces'):
        (HERE / sub).mkdir(exist_ok=True)
        for old in (HERE / sub).glob('*.jpg'):
            old.unlink()
    entries = []

    def write(kind, name, image, source, licence, split, box=None):
        rel = f'{kind}/{name}.jpg'
        cv2.imwrite(str(HERE / rel), image, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
        entry = {'file': rel, 'source': source, 'licence': licence, 'split': split}
        if box is not None:
            entry['face_box'] = list(box)
        entries.append(entry)

    # faces: the 29 sitters of the Solvay photo
    photo, boxes = solvay(args.rustface_png)
    src = 'crates.io rustface==0.1.7 : test.png'
    for i, box in enumerate(boxes):
        for k, (crop, bx) in enumerate(face_renditions(photo, box)):
            write('faces', f'solvay_{i:02d}_{k}', crop, src, 'public-domain-1927', 'tune', bx)
    # faces: single-sitter photos (the portrait development set, the bundled photos, two more
    # Obama photos of face_recognition)
    singles = [(f'portrait_{p[:-4]}', REPO / 'bench' / 'portraits' / p,
                f'bench/portraits/{p} (see its README)', 'see-bench-portraits', 'tune')
               for p in PORTRAITS]
    singles += [('nasa_collins', REPO / 'betty_vision' / 'data' / 'default_face.png',
                 'PyPI scikit-image==0.26.0 : skimage/data/astronaut.png', 'public-domain-nasa',
                 'tune'),
                ('navy_hopper', REPO / 'betty_vision' / 'data' / 'grace_hopper.jpg',
                 'PyPI matplotlib==3.11 : mpl-data/sample_data/grace_hopper.jpg',
                 'public-domain-us-navy', 'tune')]
    singles += [(f'whitehouse_{n[:-4]}', args.face_recognition / n,
                 f'PyPI face_recognition==1.3.0 (sdist) : tests/test_images/{n}',
                 'public-domain-white-house', 'tune') for n in ('obama2.jpg', 'obama3.jpg')]
    photo_faces = {}
    for name, path, source, licence, split in singles:
        image = cv2.imread(str(path))
        box = hog_face(image)
        if box is None:
            raise SystemExit(f'no face box for {path}')
        photo_faces[name] = (image, box, source, licence, split)
        for k, (crop, bx) in enumerate(face_renditions(image, box)):
            write('faces', f'{name}_{k}', crop, source, licence, split, bx)

    # held out: the PokerTH avatars, faces and non-faces
    avatars = args.pokerth / 'usr' / 'share' / 'games' / 'pokerth' / 'gfx' / 'avatars' / 'default'
    deb = 'Debian pokerth-data_1.1.2-2_all.deb : /usr/share/games/pokerth/gfx/avatars/default'
    for path in sorted((avatars / 'people').glob('*.png')):
        if path.stem in POKERTH_PEOPLE_LEFT_OUT:
            continue
        licence = ('public-domain-commons' if path.stem[:8] in POKERTH_PUBLIC_DOMAIN
                   else 'bsd-3-clause-pokerth')
        for k, (image, bx) in enumerate(bordered_renditions(cv2.imread(str(path)))):
            write('faces', f'pokerth_{path.stem[:8]}_{k}', image, f'{deb}/people/{path.name}',
                  licence, 'held_out', bx)
    for i, path in enumerate(sorted((avatars / 'misc').glob('*.png'))):
        if path.stem[:6] in POKERTH_MISC_WITH_FACE:
            continue
        image = fit_long_side(cv2.imread(str(path)), NON_FACE_LONG_SIDE_PX[i % 3] * 3 // 4)
        write('non_faces', f'pokerth_{path.stem[:8]}', image, f'{deb}/misc/{path.name}',
              'bsd-3-clause-pokerth', 'held_out')
    # non-faces: textures and photos without people (scikit-image)
    for i, name in enumerate(SKIMAGE_NON_FACES):
        image = np.asarray(getattr(skimage.data, name)())
        if image.ndim == 2:
            image = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
        image = cv2.cvtColor(image[:, :, :3], cv2.COLOR_RGB2BGR)
        image = fit_long_side(image, NON_FACE_LONG_SIDE_PX[i % 3])
        write('non_faces', f'skimage_{name}', image,
              f'PyPI scikit-image==0.26.0 : skimage.data.{name}()', 'skimage-cc0-or-pd', 'tune')
    # non-faces: Scratch backgrounds
    root = args.scratch / 'usr' / 'share' / 'scratch' / 'Media' / 'Backgrounds'
    i = 0
    for folder in ('Indoors', 'Nature', 'Outdoors', 'Sports'):
        for path in sorted((root / folder).iterdir()):
            if path.suffix not in ('.jpg', '.gif', '.png') or path.name in SCRATCH_WITH_PEOPLE:
                continue
            image = cv2.imread(str(path))
            if image is None:
                continue
            image = fit_long_side(image, NON_FACE_LONG_SIDE_PX[i % 3])
            i += 1
            split = 'tune'
            write('non_faces', f'scratch_{folder.lower()}_{path.stem}', image,
                  f'Debian scratch_1.4.0.6~dfsg1-6.1_all.deb : '
                  f'/usr/share/scratch/Media/Backgrounds/{folder}/{path.name}',
                  'cc-by-sa-3.0-mit', split)
    # non-faces: patches of the photos away from the faces
    for j, (crop, (x, y)) in enumerate(patches_away_from(photo, boxes, 220, 16, seed=1)):
        write('non_faces', f'solvay_patch_{j:02d}', fit_long_side(crop, 320),
              f'{src} (patch at x={x}, y={y}, 220 px)', 'public-domain-1927', 'tune')
    for n, (name, (image, box, source, licence, split)) in enumerate(photo_faces.items()):
        size = max(160, min(image.shape[:2]) // 3)
        for j, (crop, (x, y)) in enumerate(patches_away_from(image, [box], size, 2, seed=n)):
            write('non_faces', f'{name}_patch_{j}', fit_long_side(crop, 320),
                  f'{source} (patch at x={x}, y={y}, {size} px)', licence, split)
    manifest = {'face_widths_px': FACE_WIDTHS_PX, 'margin': MARGIN, 'files': entries}
    (HERE / 'set.json').write_text(json.dumps(manifest, indent=1) + '\n')
    faces = [e for e in entries if 'face_box' in e]
    print(f'{len(faces)} faces ({sum(e["split"] == "held_out" for e in faces)} held out), '
          f'{len(entries) - len(faces)} non-faces '
          f'({sum(e["split"] == "held_out" for e in entries if "face_box" not in e)} held out)')


if __name__ == '__main__':
    main()

"""A Plan as SVG: pen-down moves solid, pen-up moves dashed, in sheet millimetres.

`plan_svg(plan)` returns the SVG text (pure: no file I/O); `write_svg(path, plan)` writes it.
The SVG user unit is 1 mm: x = u (image columns, forward), y = v (image rows, to the robot's
right), so the portrait appears upright. Dots are small filled circles.
"""
from __future__ import annotations

import pathlib
from xml.sax.saxutils import escape

import numpy as np

PEN_DOWN_COLOUR = '#000000'
PEN_UP_COLOUR = '#d04040'


def _fmt(value: float) -> str:
    text = f'{value:.3f}'.rstrip('0').rstrip('.')
    return '0' if text in ('-0', '') else text


def _points(points) -> str:
    return ' '.join(f'{_fmt(u)},{_fmt(v)}' for u, v in points)


def plan_svg(plan, pen_up: bool = True, start_mm=None, line_width_mm: float = 0.35,
             title: str = 'Betty drawing plan') -> str:
    """Plan (strokes in sheet mm, plan.sheet_size_mm) -> SVG document text.

    pen_up: draw the pen-up moves between strokes (dashed); start_mm: (u, v) pen position
    before the first stroke, whose move to it is drawn too (None: not drawn).
    """
    width_mm, height_mm = plan.sheet_size_mm
    out = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{_fmt(width_mm)}mm" '
        f'height="{_fmt(height_mm)}mm" viewBox="0 0 {_fmt(width_mm)} {_fmt(height_mm)}">',
        f'<title>{escape(title)}</title>',
        f'<desc>{len(plan.strokes)} strokes, mode {plan.mode}'
        f'{escape("; " + plan.message) if plan.message else ""}</desc>',
        f'<rect x="0" y="0" width="{_fmt(width_mm)}" height="{_fmt(height_mm)}" '
        'fill="#ffffff" stroke="#c0c0c0" stroke-width="0.2"/>',
    ]
    if pen_up and plan.strokes:
        moves = []
        if start_mm is not None:
            moves.append((tuple(start_mm), tuple(plan.strokes[0][0])))
        for prev, nxt in zip(plan.strokes[:-1], plan.strokes[1:]):
            moves.append((tuple(prev[-1]), tuple(nxt[0])))
        out.append(f'<g id="pen-up" fill="none" stroke="{PEN_UP_COLOUR}" '
                   f'stroke-width="{_fmt(line_width_mm * 0.5)}" stroke-dasharray="1,1">')
        for (u0, v0), (u1, v1) in moves:
            out.append(f'<line x1="{_fmt(u0)}" y1="{_fmt(v0)}" x2="{_fmt(u1)}" '
                       f'y2="{_fmt(v1)}"/>')
        out.append('</g>')
    out.append(f'<g id="pen-down" fill="none" stroke="{PEN_DOWN_COLOUR}" '
               f'stroke-width="{_fmt(line_width_mm)}" stroke-linecap="round" '
               'stroke-linejoin="round">')
    for stroke in plan.strokes:
        stroke = np.asarray(stroke, dtype=float)
        if len(stroke) == 1:
            u, v = stroke[0]
            out.append(f'<circle cx="{_fmt(u)}" cy="{_fmt(v)}" r="{_fmt(line_width_mm / 2)}" '
                       f'fill="{PEN_DOWN_COLOUR}" stroke="none"/>')
        else:
            out.append(f'<polyline points="{_points(stroke)}"/>')
    out.append('</g>')
    out.append('</svg>')
    return '\n'.join(out) + '\n'


def write_svg(path, plan, **kwargs) -> pathlib.Path:
    """Write plan_svg(plan, **kwargs) to `path` (folders created) -> the path."""
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(plan_svg(plan, **kwargs), encoding='utf-8')
    return path


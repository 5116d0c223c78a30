"""svg: a plan as SVG, pen-down solid, pen-up dashed, sheet millimetres."""
import xml.etree.ElementTree as ET

import numpy as np

from betty_vision import planner
from betty_vision import svg

NS = {'s': 'http://www.w3.org/2000/svg'}


def make_plan(strokes, mode='strokes', message=''):
    return planner.Plan([np.asarray(s, float) for s in strokes], (120.0, 100.0), mode, message)


def test_strokes_and_pen_up_moves():
    plan = make_plan([[[0, 0], [10, 0], [10, 5]], [[20, 20], [30, 25]]])
    root = ET.fromstring(svg.plan_svg(plan))
    assert root.get('width') == '120mm' and root.get('viewBox') == '0 0 120 100'
    down = root.find("s:g[@id='pen-down']", NS)
    up = root.find("s:g[@id='pen-up']", NS)
    lines = down.findall('s:polyline', NS)
    assert [p.get('points') for p in lines] == ['0,0 10,0 10,5', '20,20 30,25']
    assert 'stroke-dasharray' in up.attrib and 'stroke-dasharray' not in down.attrib
    moves = up.findall('s:line', NS)
    assert len(moves) == 1
    assert [moves[0].get(k) for k in ('x1', 'y1', 'x2', 'y2')] == ['10', '5', '20', '20']


def test_start_move_and_dots():
    plan = make_plan([[[5, 5]], [[7.25, 5]]], mode='dots')
    root = ET.fromstring(svg.plan_svg(plan, start_mm=(0, 0)))
    assert len(root.findall(".//s:g[@id='pen-down']/s:circle", NS)) == 2
    assert len(root.findall(".//s:g[@id='pen-up']/s:line", NS)) == 2
    assert root.find(".//s:circle", NS).get('cx') == '5'


def test_empty_plan_is_a_valid_svg_with_its_message():
    root = ET.fromstring(svg.plan_svg(make_plan([], message='empty edge image <none>')))
    assert root.find("s:g[@id='pen-down']", NS) is not None
    assert 'empty edge image <none>' in root.find('s:desc', NS).text


def test_write_svg(tmp_path):
    path = svg.write_svg(tmp_path / 'a' / 'plan.svg', make_plan([[[0, 0], [1, 1]]]))
    assert ET.parse(path).getroot().tag.endswith('svg')

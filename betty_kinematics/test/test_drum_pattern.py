"""drum_pattern: Hydrogen .h2song and the text grid -> timed notes; errors name the place."""
import pathlib

import pytest

from betty_description import default
from betty_kinematics import drum_pattern as dp

PATTERNS = pathlib.Path(__file__).resolve().parent.parent / 'patterns'
KIT = default().drum_kit()


def song(bpm='120', swing='0', notes='', instruments=None, sequence=('p',), size='192'):
    """A minimal Hydrogen song; notes: (position, instrument id) pairs in pattern 'p'."""
    instruments = instruments or [(0, 'Kick'), (4, 'Snare Rock'), (6, 'Closed HH')]
    inst = ''.join(f'<instrument><id>{i}</id><name>{n}</name></instrument>\n'
                   for i, n in instruments)
    note_xml = ''.join(f'<note>\n<position>{p}</position><velocity>0.8</velocity>'
                       f'<instrument>{i}</instrument>\n</note>\n' for p, i in notes)
    seq = ''.join(f'<group><patternID>{s}</patternID></group>\n' for s in sequence)
    return (f'<?xml version="1.0" encoding="UTF-8"?>\n<song>\n<bpm>{bpm}</bpm>\n'
            f'<swing_factor>{swing}</swing_factor>\n<instrumentList>\n{inst}</instrumentList>\n'
            f'<patternList>\n<pattern><name>p</name><size>{size}</size><noteList>\n'
            f'{note_xml}</noteList></pattern>\n</patternList>\n'
            f'<patternSequence>\n{seq}</patternSequence>\n</song>\n')


def test_h2song_ticks_to_seconds_and_sequence():
    # 120 bpm: a quarter (48 ticks) = 0.5 s; the pattern (192 ticks) = 2 s, played twice
    p = dp.parse_h2song(song(notes=[(0, 0), (48, 4), (24, 6)], sequence=('p', 'p')))
    assert p.bpm == 120 and p.duration_s == pytest.approx(4.0)
    got = [(round(n.t_s, 9), n.pad) for n in p.notes]
    assert got == [(0.0, 'kick'), (0.25, 'hihat'), (0.5, 'snare'),
                   (2.0, 'kick'), (2.25, 'hihat'), (2.5, 'snare')]


def test_h2song_swing_delays_offbeat_sixteenths_only():
    # ticks 12 and 36 are off-beat 16ths; 0, 24, 48 are not. swing 0.5 -> 3 ticks late
    p = dp.parse_h2song(song(swing='0.5', notes=[(0, 6), (12, 6), (24, 6), (36, 6)]))
    tick = 60.0 / (120 * 48)
    assert [n.t_s for n in p.notes] == pytest.approx([0, 15 * tick, 24 * tick, 39 * tick])


def test_h2song_unknown_instrument_names_name_and_line():
    text = song(notes=[(0, 9)], instruments=[(0, 'Kick'), (9, 'Cowbell')])
    with pytest.raises(dp.PatternError) as err:
        dp.parse_h2song(text, name='x.h2song')
    line = next(i for i, s in enumerate(text.splitlines(), 1) if '<instrument>9<' in s)
    assert 'Cowbell' in str(err.value) and f'x.h2song:{line}' in str(err.value)
    # ... and a mapping by name or by id makes it playable
    for mapping in ({'cowbell': 'snare'}, {9: 'snare'}):
        assert dp.parse_h2song(text, mapping=mapping).notes[0].pad == 'snare'


def test_h2song_note_of_an_id_missing_from_the_instrument_list():
    with pytest.raises(dp.PatternError, match='unknown instrument id 7'):
        dp.parse_h2song(song(notes=[(0, 7)]))


def test_bad_xml_gives_line_and_column():
    text = song(notes=[(0, 0)]).replace('</noteList>', '</noteLst>')
    with pytest.raises(dp.PatternError) as err:
        dp.parse_h2song(text, name='broken.h2song')
    line = next(i for i, s in enumerate(text.splitlines(), 1) if '</noteLst>' in s)
    assert f'broken.h2song: bad XML at line {line}, column' in str(err.value)


@pytest.mark.parametrize('bpm', ['0', '5', '401', '-100', 'nan', 'fast'])
def test_impossible_tempo_names_value_and_range(bpm):
    with pytest.raises(dp.PatternError) as err:
        dp.parse_h2song(song(bpm=bpm, notes=[(0, 0)]), name='t.h2song')
    assert bpm in str(err.value) and '10..400' in str(err.value) and 't.h2song:3' in str(err.value)
    with pytest.raises(dp.PatternError, match='10..400'):
        dp.parse_grid(f'bpm {bpm}\nkick x...\n')


def test_h2song_sequence_naming_a_missing_pattern():
    with pytest.raises(dp.PatternError, match='"q" names no pattern'):
        dp.parse_h2song(song(notes=[(0, 0)], sequence=('p', 'q')))


def test_grid_known_values_swing_and_repeat():
    p = dp.parse_grid('bpm 60\nswing 1\nsteps_per_beat 2\nrepeat 2\nkick x.|.X\n')
    # step = 0.5 s; step 3 (odd) late by half a step; repeated after 2 s
    assert [n.t_s for n in p.notes] == pytest.approx([0.0, 1.75, 2.0, 3.75])
    assert [n.velocity for n in p.notes] == [0.8, 1.0, 0.8, 1.0]
    assert p.duration_s == pytest.approx(4.0)
    assert p.notes[1].source == 'line 5 step 4 (repeat 1)'


@pytest.mark.parametrize('text, where, words', [
    ('bpm 100\nkick x...\ncowbell x...\n', ':3', 'unknown instrument "cowbell"'),
    ('bpm 100\nkick x...\nsnare x.\n', ':3', 'has 2 steps'),
    ('bpm 100\nkick x.y.\n', ':2', "step 3 of \"kick\" is 'y'"),
    ('kick x...\n', '', 'no "bpm N" line'),
    ('bpm 100\nswing 2\nkick x...\n', ':2', 'swing 2 outside 0..1'),
    ('bpm 100\nbpm 90\nkick x...\n', ':2', 'bpm given twice'),
])
def test_grid_errors_name_the_line(text, where, words):
    with pytest.raises(dp.PatternError) as err:
        dp.parse_grid(text, name='g.txt')
    assert f'g.txt{where}' in str(err.value) and words in str(err.value)


def test_bundled_rock_beat_is_the_same_in_both_formats():
    a = dp.load(PATTERNS / 'rock_beat_100.h2song')
    b = dp.load(PATTERNS / 'rock_beat_100.txt')
    assert a.bpm == b.bpm == 100 and a.duration_s == pytest.approx(b.duration_s) \
        == pytest.approx(4 * 4 * 0.6)
    assert [(n.pad, round(n.t_s, 9)) for n in a.notes] == \
        [(n.pad, round(n.t_s, 9)) for n in b.notes]
    assert len(a.notes) == 4 * (8 + 2 + 2)


def test_mapping_to_an_unknown_pad_is_refused():
    with pytest.raises(dp.PatternError, match='no such pad'):
        dp.parse_grid('bpm 100\nkick x\n', mapping={'kick': 'cowbell'})


def test_parse_tells_the_formats_apart_and_load_reports_missing_files(tmp_path):
    assert dp.parse(song(notes=[(0, 0)])).notes[0].pad == 'kick'
    assert dp.parse('bpm 100\nhihat x\n', kit=KIT).notes[0].pad == 'hihat'
    with pytest.raises(dp.PatternError, match='cannot open'):
        dp.load(tmp_path / 'missing.h2song')


def test_h2song_patterns_of_one_column_play_together_for_the_longest():
    text = '''<song><bpm>60</bpm>
<instrumentList><instrument><id>0</id><name>Kick</name></instrument>
<instrument><id>6</id><name>Closed HH</name></instrument></instrumentList>
<patternList>
<pattern><name>long</name><size>96</size><noteList>
<note><position>48</position><instrument>0</instrument></note></noteList></pattern>
<pattern><name>short</name><size>48</size><noteList>
<note><position>24</position><instrument>6</instrument><leadlag>1</leadlag></note>
</noteList></pattern></patternList>
<patternSequence><group><patternID>long</patternID><patternID>short</patternID></group>
<group><patternID>short</patternID></group><group/></patternSequence></song>'''
    p = dp.parse_h2song(text)
    # 60 bpm: 1 s per 48 ticks; column 1 lasts 96 ticks (the longer pattern), column 2 48;
    # leadlag 1 = 5 ticks late; an empty column takes no time
    tick = 1.0 / 48
    assert [(n.pad, round(n.t_s, 9)) for n in p.notes] == [
        ('hihat', round(29 * tick, 9)), ('kick', 1.0), ('hihat', round((96 + 29) * tick, 9))]
    assert p.duration_s == pytest.approx(3.0)

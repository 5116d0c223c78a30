"""Drum patterns -> timed notes on the pads of betty.yaml `drum_kit`. Pure: no rclpy.

Two formats, both giving a `Pattern` (bpm, swing, notes sorted by time):

* Hydrogen's song file (``.h2song``, XML), read directly: ``<bpm>``, ``<swing_factor>``,
  ``<instrumentList>`` (id, name), ``<patternList>`` (each ``<pattern>`` with ``<name>``,
  ``<size>`` in ticks and ``<noteList>`` of ``<note>`` with ``<position>``, ``<velocity>``,
  ``<instrument>`` id) and ``<patternSequence>`` (each ``<group>`` is one column of the song;
  its ``<patternID>`` patterns play together, the column lasts as long as its longest
  pattern). Hydrogen's timing: 48 ticks per quarter note (``TICKS_PER_BEAT``), so a note at
  tick n plays at n * 60 / (bpm * 48) s from its column's start; swing delays the off-beat
  16th notes (ticks that are a multiple of 12 but not of 24) by swing_factor * 6 ticks, as
  Hydrogen's audio engine does (MAX_NOTES / 32 = 6). ``<leadlag>`` (-1..1, at most 5 ticks
  early / late) is honoured too.
* A plain text grid (``.txt`` / anything else), one character per step::

      # a comment; blank lines are ignored
      bpm 100                    # quarter notes per minute, 10..400 (Hydrogen's range)
      swing 0                    # 0..1: off-beat steps late by swing * half a step
      steps_per_beat 4           # optional, default 4 (16th notes)
      repeat 4                   # optional, default 1: the grid is played this many times
      hihat  x.x.x.x.x.x.x.x.    # instrument or pad name, then the steps
      snare  ....x.......x...
      kick   x.......x.......

  Steps: ``x`` = hit, ``X`` = accented hit (velocity 1.0, ``x`` = 0.8), ``.`` or ``-`` =
  rest; ``|`` and spaces inside the steps are ignored (bar lines). Every row must have the
  same number of steps. The same instrument twice adds both rows.

Instruments are mapped to pads by `mapping` (instrument name, case-insensitive, or Hydrogen
id -> pad name) and then by the pads' own ``instruments`` lists in betty.yaml; a pad name
maps to itself. Every error is a `PatternError` naming the file and the place: the line (and
column for bad XML, from the parser), the element, the value and what is allowed.
"""
from __future__ import annotations

import dataclasses
import math
import pathlib
import re
from xml.etree import ElementTree
import xml.parsers.expat

from betty_description import default as _default_model

TICKS_PER_BEAT = 48          # Hydrogen: ticks per quarter note
SWING_TICKS = 6              # Hydrogen: MAX_NOTES (192) / 32, the delay at swing 1
LEADLAG_TICKS = 5            # Hydrogen: leadlag 1 = 5 ticks late
MIN_BPM = 10.0               # Hydrogen's tempo range
MAX_BPM = 400.0
MAX_REPEAT = 1000             # a grid's `repeat` (each repeat copies every note)
GRID_VELOCITY = {'x': 0.8, 'X': 1.0, 'o': 0.8, 'O': 1.0}
GRID_REST = set('.-_')


class PatternError(ValueError):
    """A pattern that cannot be played; the message names the file, place and value."""


@dataclasses.dataclass(frozen=True)
class Note:
    """One planned hit: time from the pattern's start [s], pad name, velocity 0..1, and where
    it came from (e.g. 'line 7 step 5' or 'pattern "verse" note at line 40')."""
    t_s: float
    pad: str
    velocity: float
    instrument: str
    source: str


@dataclasses.dataclass(frozen=True)
class Pattern:
    bpm: float
    swing: float
    notes: tuple                # tuple[Note], sorted by time
    duration_s: float           # length of the whole pattern (last column / grid end)
    source: str                 # file name or '<text>'

    @property
    def pads(self) -> list:
        return sorted({n.pad for n in self.notes})


# -- instrument -> pad ---------------------------------------------------------------------
class PadMap:
    """Instrument name or Hydrogen id -> pad name (see the module docstring)."""

    def __init__(self, kit, mapping=None):
        self.kit = kit
        self.by_name = {}
        for pad in kit.pads:
            self.by_name[pad.name.lower()] = pad.name
            for inst in pad.instruments:
                self.by_name.setdefault(inst, pad.name)
        self.by_id = {}
        for key, pad in (mapping or {}).items():
            if pad not in kit.pad_names:
                raise PatternError(f'mapping {key!r} -> {pad!r}: no such pad; known: '
                                   f'{", ".join(kit.pad_names)}')
            if isinstance(key, int) and not isinstance(key, bool):
                self.by_id[key] = pad
            else:
                self.by_name[str(key).strip().lower()] = pad

    def pad(self, name: str, inst_id=None):
        if inst_id is not None and inst_id in self.by_id:
            return self.by_id[inst_id]
        return self.by_name.get(name.strip().lower())

    def known(self) -> str:
        return ', '.join(sorted(self.by_name))


def _check_bpm(value, where) -> float:
    try:
        bpm = float(value)
    except (TypeError, ValueError):
        raise PatternError(f'{where}: tempo {value!r} is not a number (allowed: '
                           f'{MIN_BPM:g}..{MAX_BPM:g} bpm)') from None
    if not (math.isfinite(bpm) and MIN_BPM <= bpm <= MAX_BPM):
        raise PatternError(f'{where}: impossible tempo {value} bpm (allowed: '
                           f'{MIN_BPM:g}..{MAX_BPM:g} bpm)')
    return bpm


def _check_swing(value, where) -> float:
    try:
        swing = float(value)
    except (TypeError, ValueError):
        raise PatternError(f'{where}: swing {value!r} is not a number (allowed: 0..1)') from None
    if not (math.isfinite(swing) and 0.0 <= swing <= 1.0):
        raise PatternError(f'{where}: swing {value} outside 0..1')
    return swing


# -- Hydrogen .h2song ----------------------------------------------------------------------
def _parse_xml(text: str, name: str):
    """ElementTree of `text` plus {id(element): line}; PatternError with line/col if bad."""
    builder = ElementTree.TreeBuilder()
    lines = {}
    parser = xml.parsers.expat.ParserCreate()

    def start(tag, attrs):
        elem = builder.start(tag, attrs)
        lines[id(elem)] = parser.CurrentLineNumber

    parser.StartElementHandler = start
    parser.EndElementHandler = builder.end
    parser.CharacterDataHandler = builder.data
    try:
        parser.Parse(text, True)
    except xml.parsers.expat.ExpatError as exc:
        raise PatternError(f'{name}: bad XML at line {exc.lineno}, column {exc.offset + 1}: '
                           f'{xml.parsers.expat.ErrorString(exc.code)}') from None
    return builder.close(), lines


class _SongXml:
    """Where-am-I and required-child lookups on one parsed .h2song (for error messages)."""

    def __init__(self, name: str, lines: dict):
        self.name = name
        self.lines = lines

    def at(self, elem) -> str:
        """'file:line' of `elem`, '?' for the line if unknown."""
        return f'{self.name}:{self.lines.get(id(elem), "?")}'

    def line(self, elem):
        """Line number of `elem`, '?' if unknown."""
        return self.lines.get(id(elem), '?')

    def child_text(self, elem, tag, default=None):
        """(stripped text, element) of `elem`'s <tag>; (default, elem) if it has none and a
        default is given, else PatternError."""
        c = elem.find(tag)
        if c is None or c.text is None or not c.text.strip():
            if default is not None:
                return default, elem
            raise PatternError(f'{self.at(elem)}: <{elem.tag}> has no <{tag}>')
        return c.text.strip(), c


def parse_h2song(text: str, kit=None, mapping=None, name: str = '<h2song>') -> Pattern:
    """Hydrogen song XML -> Pattern (see the module docstring)."""
    kit = kit or _default_model().drum_kit()
    pads = PadMap(kit, mapping)
    root, lines = _parse_xml(text, name)
    xml = _SongXml(name, lines)
    if root.tag != 'song':
        raise PatternError(f'{xml.at(root)}: root element <{root.tag}>, expected <song> '
                           '(a Hydrogen .h2song file)')
    bpm_text, bpm_elem = xml.child_text(root, 'bpm')
    bpm = _check_bpm(bpm_text, f'{xml.at(bpm_elem)} <bpm>')
    swing_text, swing_elem = xml.child_text(root, 'swing_factor', '0')
    swing = _check_swing(swing_text, f'{xml.at(swing_elem)} <swing_factor>')
    tick_s = 60.0 / (bpm * TICKS_PER_BEAT)
    instruments = _h2_instruments(root, xml)
    patterns = {}
    for pat in root.iterfind('patternList/pattern'):
        pname, _ = xml.child_text(pat, 'name')
        patterns[pname] = _h2_pattern(pat, pname, xml, instruments, pads, kit)
    out, song_ticks = _h2_sequence(root, xml, patterns, swing, tick_s)
    return Pattern(bpm, swing, tuple(out), song_ticks * tick_s, name)


def _h2_instruments(root, xml: _SongXml) -> dict:
    """The <instrumentList> -> {Hydrogen id: instrument name}."""
    instruments = {}
    for inst in root.iterfind('instrumentList/instrument'):
        id_text, id_elem = xml.child_text(inst, 'id')
        try:
            inst_id = int(id_text)
        except ValueError:
            raise PatternError(f'{xml.at(id_elem)}: instrument id {id_text!r} is not an '
                               'integer') from None
        inst_name, _ = xml.child_text(inst, 'name', f'instrument {inst_id}')
        instruments[inst_id] = inst_name
    return instruments


def _h2_pattern(pat, pname, xml: _SongXml, instruments, pads, kit) -> tuple:
    """One <pattern> -> (size [ticks], [(position, pad, velocity, instrument, line,
    leadlag)]), every note checked."""
    size_text, size_elem = xml.child_text(pat, 'size', str(4 * TICKS_PER_BEAT))
    try:
        size = int(size_text)
    except ValueError:
        raise PatternError(f'{xml.at(size_elem)}: pattern "{pname}" <size> {size_text!r} is '
                           'not an integer number of ticks') from None
    if size <= 0:
        raise PatternError(f'{xml.at(size_elem)}: pattern "{pname}" <size> {size} must be > 0')
    notes = [_h2_note(note, pname, size, xml, instruments, pads, kit)
             for note in pat.iterfind('noteList/note')]
    return size, notes


def _h2_note(note, pname, size, xml: _SongXml, instruments, pads, kit) -> tuple:
    """One <note> of pattern `pname` -> (position, pad, velocity, instrument name, line,
    leadlag clipped to -1..1); PatternError for a bad value or an unplayable instrument."""
    pos_text, pos_elem = xml.child_text(note, 'position')
    inst_text, inst_elem = xml.child_text(note, 'instrument')
    vel_text, vel_elem = xml.child_text(note, 'velocity', '0.8')
    lag_text, _ = xml.child_text(note, 'leadlag', '0')
    try:
        pos, inst_id = int(pos_text), int(inst_text)
        vel, lag = float(vel_text), float(lag_text)
    except ValueError:
        raise PatternError(f'{xml.at(note)}: note with a non-numeric position, instrument, '
                           f'velocity or leadlag ({pos_text!r}, {inst_text!r}, '
                           f'{vel_text!r}, {lag_text!r})') from None
    if not 0 <= pos < size:
        raise PatternError(f'{xml.at(pos_elem)}: note position {pos} outside pattern '
                           f'"{pname}" of {size} ticks')
    if inst_id not in instruments:
        raise PatternError(f'{xml.at(inst_elem)}: unknown instrument id {inst_id} in '
                           f'pattern "{pname}" (the instrumentList has ids '
                           f'{sorted(instruments)})')
    inst_name = instruments[inst_id]
    pad = pads.pad(inst_name, inst_id)
    if pad is None:
        raise PatternError(f'{xml.at(inst_elem)}: unknown instrument "{inst_name}" (id '
                           f'{inst_id}) in pattern "{pname}": no pad plays it; map '
                           f'it to one of {", ".join(kit.pad_names)} (known '
                           f'instruments: {pads.known()})')
    if not (math.isfinite(vel) and 0.0 <= vel <= 1.0):
        raise PatternError(f'{xml.at(vel_elem)}: note velocity {vel_text} outside 0..1')
    return pos, pad, vel, inst_name, xml.line(note), max(-1.0, min(1.0, lag))


def _h2_sequence(root, xml: _SongXml, patterns, swing, tick_s) -> tuple:
    """The <patternSequence> -> (notes sorted by time and pad, song length [ticks]); each
    <group> is a column as long as its longest pattern."""
    groups = list(root.iterfind('patternSequence/group'))
    if not groups:
        raise PatternError(f'{xml.at(root)}: the <patternSequence> is empty: nothing to play')
    out = []
    column_start_tick = 0.0
    for group in groups:
        ids = [e for e in group.findall('patternID')]
        if not ids:                     # an empty column plays nothing and takes no time
            continue
        length = 0
        for e in ids:
            pname = (e.text or '').strip()
            if pname not in patterns:
                raise PatternError(f'{xml.at(e)}: <patternID> "{pname}" names no pattern of '
                                   f'the <patternList> ({", ".join(sorted(patterns))})')
            size, notes = patterns[pname]
            length = max(length, size)
            for pos, pad, vel, inst_name, line, lag in notes:
                tick = pos
                if pos % (TICKS_PER_BEAT // 4) == 0 and pos % (TICKS_PER_BEAT // 2) != 0:
                    tick = pos + swing * SWING_TICKS
                tick += lag * LEADLAG_TICKS
                out.append(Note((column_start_tick + tick) * tick_s, pad, vel, inst_name,
                                f'pattern "{pname}" note at line {line}, tick {pos}'))
        column_start_tick += length
    out.sort(key=lambda n: (n.t_s, n.pad))
    return out, column_start_tick


# -- text grid -----------------------------------------------------------------------------
_SETTING = re.compile(r'^(bpm|swing|steps_per_beat|repeat)\s+(\S+)$', re.IGNORECASE)


def parse_grid(text: str, kit=None, mapping=None, name: str = '<grid>',
               max_notes: int | None = None) -> Pattern:
    """Text grid -> Pattern (format in the module docstring)."""
    kit = kit or _default_model().drum_kit()
    pads = PadMap(kit, mapping)
    settings = {}
    rows = []
    for lineno, raw in enumerate(text.splitlines(), 1):
        line = raw.split('#', 1)[0].strip()
        if not line:
            continue
        where = f'{name}:{lineno}'
        m = _SETTING.match(line)
        if m:
            key = m.group(1).lower()
            if key in settings:
                raise PatternError(f'{where}: {key} given twice (first on line '
                                   f'{settings[key][1]})')
            settings[key] = (m.group(2), lineno)
            continue
        parts = line.split(None, 1)
        if len(parts) != 2:
            raise PatternError(f'{where}: expected "INSTRUMENT STEPS" or a setting (bpm, '
                               f'swing, steps_per_beat, repeat), got {line!r}')
        inst, steps = parts
        pad = pads.pad(inst)
        if pad is None:
            raise PatternError(f'{where}: unknown instrument "{inst}": no pad plays it; use '
                               f'one of {pads.known()} or map it to a pad')
        cells = [c for c in steps if c not in '| \t']
        for col, c in enumerate(cells, 1):
            if c not in GRID_VELOCITY and c not in GRID_REST:
                raise PatternError(f'{where}: step {col} of "{inst}" is {c!r}; use x or X '
                                   '(hit), . or - (rest), | (bar line)')
        rows.append((inst, pad, cells, lineno))
    if 'bpm' not in settings:
        raise PatternError(f'{name}: no "bpm N" line (allowed tempo: {MIN_BPM:g}..'
                           f'{MAX_BPM:g} bpm)')
    bpm = _check_bpm(settings['bpm'][0], f'{name}:{settings["bpm"][1]} bpm')
    swing = 0.0
    if 'swing' in settings:
        swing = _check_swing(settings['swing'][0], f'{name}:{settings["swing"][1]} swing')
    per_beat, repeat = 4, 1
    for key in ('steps_per_beat', 'repeat'):
        if key in settings:
            value, lineno = settings[key]
            try:
                number = int(value)
            except ValueError:
                number = 0
            if number < 1 or (key == 'steps_per_beat' and number > 48) or \
                    (key == 'repeat' and number > MAX_REPEAT):
                limit = '1..48' if key == 'steps_per_beat' else f'1..{MAX_REPEAT}'
                raise PatternError(f'{name}:{lineno}: {key} {value!r} must be an integer '
                                   f'{limit}')
            if key == 'steps_per_beat':
                per_beat = number
            else:
                repeat = number
    if not rows:
        raise PatternError(f'{name}: no instrument rows: nothing to play')
    n_steps = len(rows[0][2])
    for inst, _, cells, lineno in rows:
        if len(cells) != n_steps:
            raise PatternError(f'{name}:{lineno}: "{inst}" has {len(cells)} steps, the first '
                               f'row (line {rows[0][3]}) has {n_steps}')
    hits = repeat * sum(c in GRID_VELOCITY for _, _, cells, _ in rows for c in cells)
    if max_notes is not None and hits > max_notes:     # counted before any note is made
        raise PatternError(f'{name}: {hits} notes, more than max_notes {max_notes}')
    step_s = 60.0 / (bpm * per_beat)
    out = []
    for r in range(repeat):
        for inst, pad, cells, lineno in rows:
            for k, c in enumerate(cells):
                if c in GRID_VELOCITY:
                    late = swing * 0.5 * step_s if k % 2 == 1 else 0.0
                    out.append(Note((r * n_steps + k) * step_s + late, pad, GRID_VELOCITY[c],
                                    inst, f'line {lineno} step {k + 1}'
                                    + (f' (repeat {r + 1})' if repeat > 1 else '')))
    out.sort(key=lambda n: (n.t_s, n.pad))
    return Pattern(bpm, swing, tuple(out), repeat * n_steps * step_s, name)


# -- entry points --------------------------------------------------------------------------
def parse(text: str, kit=None, mapping=None, name: str = '<text>',
          max_notes: int | None = None) -> Pattern:
    """Either format, told apart by content: XML (starts with '<') or the text grid."""
    if text.lstrip().startswith('<'):
        return parse_h2song(text, kit, mapping, name)
    return parse_grid(text, kit, mapping, name, max_notes)


def read_file(path, max_bytes: int = 1 << 20) -> str:
    """The text of a pattern file: a regular file (not a FIFO or a device, which could block
    or never end) of at most max_bytes, UTF-8. PatternError names the file and the reason."""
    import os
    import stat
    path = pathlib.Path(path)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except OSError as exc:
        raise PatternError(f'{path}: cannot open the pattern: {exc.strerror}') from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise PatternError(f'{path}: not a regular file')
        data = os.read(fd, max_bytes + 1)           # /proc files say size 0: read, bounded
    except OSError as exc:
        raise PatternError(f'{path}: cannot read the pattern: {exc.strerror}') from None
    finally:
        os.close(fd)
    if len(data) > max_bytes:
        raise PatternError(f'{path}: larger than {max_bytes} bytes')
    try:
        return data.decode('utf-8')
    except UnicodeDecodeError:
        raise PatternError(f'{path}: not UTF-8 text') from None


def load(path, kit=None, mapping=None, max_bytes: int = 1 << 20,
         max_notes: int | None = None) -> Pattern:
    """A pattern file: ``.h2song`` / ``.xml`` as Hydrogen XML, anything else by content."""
    path = pathlib.Path(path)
    text = read_file(path, max_bytes)
    if path.suffix.lower() in ('.h2song', '.xml'):
        return parse_h2song(text, kit, mapping, str(path))
    return parse(text, kit, mapping, str(path), max_notes)

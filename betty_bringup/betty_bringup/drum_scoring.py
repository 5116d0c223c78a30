"""The pure parts of `betty drum`: matching hits to planned notes, the hits as drum sounds,
the timing plot. No rclpy; drum.py feeds them what it saw on the graph.

    score(plan, hits)               -> {'notes', 'extra', 'summary'} for hits.json
    robot_hits(seen)                -> hits found in the servos' position reports
    render_wav(path, events)        -> seconds of 44.1 kHz 16-bit mono written
    plot_timing(path, scored, pads, title)
"""
from __future__ import annotations

import wave

import numpy as np

MATCH_WINDOW_S = 0.15      # a hit this close to a planned note (same pad) can be its hit
SAMPLE_RATE_HZ = 44100


def score(plan: dict, hits: list, window_s: float = MATCH_WINDOW_S) -> dict:
    """Match planned notes to actual hits; plan: /betty/drum_plan JSON, hits: the
    /betty/drum_hits records. Times on the trajectory's clock.

    Each note takes the nearest unused hit on its pad within `window_s` (notes in time
    order). Returns {'notes': [...], 'extra': [...], 'summary': {...}}; timing error =
    actual - planned [s].
    """
    unused = list(range(len(hits)))
    rows = []
    for note in sorted(plan['notes'], key=lambda n: n['t_s']):
        best = None
        for i in unused:
            h = hits[i]
            if h['pad'] != note['pad']:
                continue
            err = h['trajectory_t_s'] - note['t_s']
            if abs(err) <= window_s and (best is None or abs(err) < abs(best[1])):
                best = (i, err)
        row = {'planned': {k: note[k] for k in ('index', 't_s', 'pattern_t_s', 'pad', 'arm',
                                                 'speed_m_s', 'velocity', 'source')},
               'actual': None, 'error_s': None, 'right_pad': False}
        if best is not None:
            i, err = best
            unused.remove(i)
            h = hits[i]
            row['actual'] = {'t_s': h['trajectory_t_s'], 'pad': h['pad'], 'arm': h['arm'],
                             'speed_m_s': h['speed_m_s'], 'sim_time_s': h['t_s']}
            row['error_s'] = round(err, 6)
            row['right_pad'] = h['pad'] == note['pad'] and h['arm'] == note['arm']
        rows.append(row)
    extra = [{'t_s': hits[i]['trajectory_t_s'], 'pad': hits[i]['pad'],
              'arm': hits[i]['arm'], 'speed_m_s': hits[i]['speed_m_s']} for i in unused]
    errors = np.array([r['error_s'] for r in rows if r['error_s'] is not None])
    summary = {'planned': len(rows), 'hit': int(len(errors)),
               'missed': sum(r['actual'] is None for r in rows),
               'extra': len(extra),
               'wrong_pad_or_arm': sum(r['actual'] is not None and not r['right_pad']
                                       for r in rows)}
    if len(errors):
        summary.update({'median_error_ms': round(1000 * float(np.median(errors)), 3),
                        'median_abs_error_ms': round(1000 * float(np.median(np.abs(errors))),
                                                     3),
                        'max_abs_error_ms': round(1000 * float(np.max(np.abs(errors))), 3),
                        'mean_speed_m_s': round(float(np.mean(
                            [r['actual']['speed_m_s'] for r in rows if r['actual']])), 4)})
    return {'notes': rows, 'extra': extra, 'summary': summary}


def robot_hits(seen) -> list:
    """Hits in the robot's /joint_states (Seen.joint_samples), on the trajectory's clock:
    the records score() takes."""
    from betty_kinematics import drum_sensing
    if seen.trajectory_t_s is None or len(seen.joint_samples) < 2:
        return []
    samples = sorted(seen.joint_samples)
    t = np.array([s for s, _ in samples])
    keep = np.concatenate([[True], np.diff(t) > 0])
    t = t[keep]
    q = np.array([p for _, p in samples], float)[keep]
    hits = drum_sensing.hits_from_positions(t, q, seen.joint_names)
    t0 = seen.trajectory_t_s
    return [dict(h, t_s=round(h['t_s'] - t0, 6), trajectory_t_s=round(h['t_s'] - t0, 6))
            for h in hits]


def _voice(pad: str, rate: int, rng) -> np.ndarray:
    """One drum sound, unit peak: kick (falling sine), snare (tone + noise), tom (sine),
    hi-hat (differentiated noise, short); anything else: a click."""
    def t(dur):
        return np.arange(int(dur * rate)) / rate
    name = pad.lower()
    if 'kick' in name or 'bass' in name:
        x = t(0.35)
        phase = 2 * np.pi * (45 * x + (110 / 18.0) * (1 - np.exp(-18 * x)))
        s = np.sin(phase) * np.exp(-x / 0.12)
    elif 'snare' in name:
        x = t(0.25)
        s = 0.45 * np.sin(2 * np.pi * 190 * x) * np.exp(-x / 0.05) \
            + 0.8 * rng.standard_normal(len(x)) * np.exp(-x / 0.07)
    elif 'tom' in name:
        x = t(0.4)
        s = np.sin(2 * np.pi * (110 * x - 20 * x * x)) * np.exp(-x / 0.15)
    elif 'hat' in name or 'hh' in name or 'ride' in name or 'crash' in name:
        x = t(0.12)
        noise = np.diff(rng.standard_normal(len(x) + 1))
        s = noise * np.exp(-x / 0.025)
    else:
        x = t(0.05)
        s = rng.standard_normal(len(x)) * np.exp(-x / 0.01)
    return s / max(1e-9, float(np.max(np.abs(s))))


def render_wav(path, events, rate: int = SAMPLE_RATE_HZ, tail_s: float = 0.6,
               seed: int = 0) -> float:
    """events: [(t_s, pad, gain 0..1)] -> a 16-bit mono WAV at `path`; returns its length
    [s]. Times are shifted so the first event sounds 0.2 s into the file."""
    rng = np.random.default_rng(seed)
    events = sorted(events)
    t0 = (events[0][0] - 0.2) if events else 0.0
    length = ((events[-1][0] - t0) if events else 0.0) + tail_s
    out = np.zeros(int(length * rate) + 1)
    voices = {}
    for t_s, pad, gain in events:
        v = voices.setdefault(pad, _voice(pad, rate, rng))
        start = int(round((t_s - t0) * rate))
        end = min(len(out), start + len(v))
        out[start:end] += gain * v[:end - start]
    peak = float(np.max(np.abs(out))) if len(out) else 0.0
    if peak > 0:
        out *= 0.9 / peak
    pcm = np.round(out * 32767).astype('<i2')
    with wave.open(str(path), 'wb') as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(rate)
        w.writeframes(pcm.tobytes())
    return len(out) / rate


def plot_timing(path, scored: dict, pads: list, title: str) -> None:
    """timing.png: error per note over time (per pad, the +-20 ms band) and the lanes."""
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib import pyplot as plt
    rows = scored['notes']
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True,
                                   gridspec_kw={'height_ratios': [3, 2]})
    colors = plt.rcParams['axes.prop_cycle'].by_key()['color']
    ax1.axhspan(-20, 20, color='0.9', label='+-20 ms')
    ax1.axhline(0, color='0.5', lw=0.8)
    lane = {p: i for i, p in enumerate(pads)}
    for k, pad in enumerate(pads):
        c = colors[k % len(colors)]
        mine = [r for r in rows if r['planned']['pad'] == pad and r['error_s'] is not None]
        if mine:
            ax1.plot([r['planned']['pattern_t_s'] for r in mine],
                     [1000 * r['error_s'] for r in mine], 'o', color=c, ms=5, label=pad)
        planned = [r['planned']['pattern_t_s'] for r in rows if r['planned']['pad'] == pad]
        ax2.plot(planned, [lane[pad]] * len(planned), '|', color='0.3', ms=16, mew=1.5)
        actual = [r['planned']['pattern_t_s'] + r['error_s'] for r in mine]
        ax2.plot(actual, [lane[pad]] * len(actual), 'o', color=c, ms=5)
    missed = [r for r in rows if r['actual'] is None]
    if missed:
        ax2.plot([r['planned']['pattern_t_s'] for r in missed],
                 [lane.get(r['planned']['pad'], -1) for r in missed], 'x', color='red',
                 ms=9, mew=2, label='missed')
    offset = (rows[0]['planned']['t_s'] - rows[0]['planned']['pattern_t_s']) if rows else 0.0
    extra = scored['extra']
    if extra:
        ax2.plot([e['t_s'] - offset for e in extra], [lane.get(e['pad'], -1) for e in extra],
                 '*', color='red', ms=10, label='extra hit')
    s = scored['summary']
    ax1.set_ylabel('timing error [ms] (actual - planned)')
    lim = max(30.0, 1.2 * s.get('max_abs_error_ms', 0.0))
    ax1.set_ylim(-lim, lim)
    ax1.legend(loc='upper right', ncol=len(pads) + 1, fontsize=8)
    ax1.set_title(f'{title}\n{s["hit"]}/{s["planned"]} notes hit, {s["missed"]} missed, '
                  f'{s["extra"]} extra; median error {s.get("median_error_ms", "-")} ms, '
                  f'max |error| {s.get("max_abs_error_ms", "-")} ms', fontsize=10)
    ax2.set_yticks(range(len(pads)))
    ax2.set_yticklabels(pads)
    ax2.set_ylim(-0.7, len(pads) - 0.3)
    ax2.set_xlabel('pattern time [s]')
    ax2.set_ylabel('planned | / actual o')
    if missed or extra:
        ax2.legend(loc='upper right', fontsize=8)
    ax1.grid(alpha=0.3)
    ax2.grid(alpha=0.3, axis='x')
    fig.tight_layout()
    fig.savefig(str(path), dpi=110)
    plt.close(fig)


# -- the graph -------------------------------------------------------------------------------

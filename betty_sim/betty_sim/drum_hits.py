"""Drum hits from MuJoCo contacts: every stick/hand contact with a pad -> a hit event.

Pure: reads a mujoco MjModel / MjData, never imports rclpy.

    hits = HitDetector(model)          # model of the drum scene (mjcf.load_model(drums=True))
    new = hits.sample(data)            # after each physics step: the hits that began now
    hits.events                        # every HitEvent so far

The stick is the hand: any collision geom of a forearm body (``r_forearm``: forearm, pen
shaft, pen nib; ``l_forearm``: forearm, whose rounded end is the left hand) touching a pad
geom (``pad_<name>``, betty_description.mjcf) is a contact. A hit is the start of a contact
of one hand with one pad; a contact that breaks and starts again within `debounce_s` is the
same hit (the bounce of one strike), so a hand resting on a pad is one hit, not many. The
hit's speed is the hand's downward speed (the DH end point, site ``r_hand`` / ``l_hand``,
along -y) at the sample just before the contact began, so it is the impact speed, not the
speed after the pad stopped the hand.
"""
from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

PAD_PREFIX = 'pad_'
HANDS = {'right': ('r_forearm', 'r_hand'), 'left': ('l_forearm', 'l_hand')}


@dataclasses.dataclass(frozen=True)
class HitEvent:
    t_s: float            # sim time the contact began [s]
    pad: str
    arm: str              # 'right' or 'left'
    speed_m_s: float      # downward hand speed at impact [m/s] (negative = moving up)
    geom: str             # the hand geom that touched

    def as_dict(self) -> dict:
        return {'t_s': round(self.t_s, 6), 'pad': self.pad, 'arm': self.arm,
                'speed_m_s': round(self.speed_m_s, 4), 'geom': self.geom}


class HitDetector:
    """Hits of the hands on the pads, from the contacts of each sampled step."""

    def __init__(self, model, debounce_s: float = 0.03):
        if not debounce_s >= 0:
            raise ValueError(f'debounce_s must be >= 0, got {debounce_s!r}')
        self.debounce_s = float(debounce_s)
        self.pad_of_geom = {}
        for g in range(model.ngeom):
            name = model.geom(g).name
            if name.startswith(PAD_PREFIX):
                self.pad_of_geom[g] = name[len(PAD_PREFIX):]
        self.arm_of_geom = {}
        self.site = {}
        for arm, (body, site) in HANDS.items():
            b = model.body(body).id
            for g in range(model.ngeom):
                if model.geom_bodyid[g] == b and (model.geom_contype[g]
                                                  or model.geom_conaffinity[g]):
                    self.arm_of_geom[g] = arm
            self.site[arm] = model.site(site).id
        self.model = model
        self.pairs = set()          # sorted (geom, geom) keys of hand-pad pairs
        for p in self.pad_of_geom:
            for h in self.arm_of_geom:
                self.pairs.add((p, h) if p < h else (h, p))
        self._vel = np.zeros(6)
        self.reset()

    @property
    def pads(self) -> list:
        return sorted(self.pad_of_geom.values())

    def reset(self) -> None:
        self.events: list = []
        self.active: dict = {}            # (pad, arm) -> hand geom name, touching now
        self._released: dict = {}         # (pad, arm) -> time the contact last ended
        self._down_speed = {arm: 0.0 for arm in HANDS}

    def hand_down_speed(self, data, arm) -> float:
        """Downward (-y) speed of the hand's DH end point now [m/s]."""
        mujoco.mj_objectVelocity(self.model, data, mujoco.mjtObj.mjOBJ_SITE, self.site[arm],
                                 self._vel, 0)
        return float(-self._vel[4])

    def sample(self, data) -> list:
        """Read the contacts of the current step; returns the hits that began now."""
        t = float(data.time)
        touching = {}
        if data.ncon and self.pad_of_geom:
            for g1, g2 in data.contact.geom[:data.ncon].tolist():
                key = (g1, g2) if g1 < g2 else (g2, g1)
                if key not in self.pairs:
                    continue
                pad_g, hand_g = (g1, g2) if g1 in self.pad_of_geom else (g2, g1)
                pair = (self.pad_of_geom[pad_g], self.arm_of_geom[hand_g])
                touching.setdefault(pair, self.model.geom(hand_g).name)
        new = []
        for pair, geom in touching.items():
            if pair in self.active:
                continue
            released = self._released.get(pair)
            if released is not None and t - released <= self.debounce_s:
                continue                   # the same strike bouncing
            ev = HitEvent(t, pair[0], pair[1], self._down_speed[pair[1]], geom)
            self.events.append(ev)
            new.append(ev)
        for pair in self.active:
            if pair not in touching:
                self._released[pair] = t
        self.active = touching
        for arm in HANDS:      # the speed before the next step's contacts (impact speed)
            self._down_speed[arm] = self.hand_down_speed(data, arm)
        return new

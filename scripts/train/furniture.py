#!/usr/bin/env python3
"""Procedural furniture for training the bundled demo model.

Chairs, tables and lamps built from simple surface primitives (boxes, cylinder
frusta, spherical caps, spheres), sampled area-uniformly, with a part label per
point from the project's part tables (src/segment/parts.cpp, BlendedPC
`CATEGORIES` in point_e/util/point_cloud.py):

    chair: back 0, seat 1, leg 2, arm 3
    table: top 0, leg 1, support 2
    lamp:  base 0, shade 1, bulb 2, tube 3

Frames (BlendedPC PointCloud.load_shapetalk; src/edit/prepare.cpp):
  * Shapes are built in ShapeTalk's frame: Y up, the chair's back towards -Z.
  * `normalize` centres the bounding box at the origin and scales the largest
    radius to 0.4, which is what the engine does to a Y-up PLY/OBJ input
    (kShapeTalkRadius) and how ShapeTalk's NPZ clouds lie (radius ~0.37-0.42).
  * The diffusion model works in Point-E's frame, Z up: P = (-z, x, y)
    (`shapetalk_to_pointe`), raw units (the sampler's scaled space is x2).

Edit pairs: `make_pair` changes ONE attribute of a random shape and returns the
source, the target (in the SOURCE's normalisation, so every unchanged part is
at the same place in both), the part that changed and a ShapeTalk-style prompt
("the target has shorter legs", "a chair with a thick seat"). Unchanged parts
are built from the same parameters, so they are identical geometry; edits are
built so that they stay local (legs grow down from a fixed seat, a seat
thickens downwards over legs that reach into it, a shade scales about the tube
top, ...).

Everything is deterministic: a (seed, index) pair gives the same shape, the
same points and the same prompt on every machine (numpy PCG64 via SeedSequence).

CLI:
  furniture.py dump --out DIR [--category chair] [--count 4] [--seed 0] [--points 4096]
      writes <cat>-<i>.ply (xyz + per-part colours + label), .npz (ShapeTalk layout:
      `pointcloud` [N,3] float32 Y-up, plus `labels`) and .json (part names, parameters)
  furniture.py pairs --out DIR [--count 4] [--seed 0] [--attribute NAME]
      writes source/target PLY files and a pairs.json with prompts and attributes
  furniture.py prompts        prints the prompt corpus (for the BPE vocabulary)
"""
import argparse
import json
import math
import os
import sys

import numpy as np

CATEGORIES = ["chair", "table", "lamp"]
# src/segment/parts.cpp kCategories (the label order is the segmenter's output order).
PARTS = {
    "chair": ["back", "seat", "leg", "arm"],
    "table": ["top", "leg", "support"],
    "lamp": ["base", "shade", "bulb", "tube"],
}
SHAPETALK_RADIUS = 0.4  # include/blendedpc/edit/pipeline.hpp kShapeTalkRadius
RAW_LIMIT = 0.49        # x0 is clamped to [-1, 1] in the x2-scaled space: raw |coord| <= 0.5


def part_label(category, part):
    return PARTS[category].index(part)


# ---------------------------------------------------------------------------------------------
# Surface primitives. Each has area() and sample(n, rng) -> (n, 3), area-uniform.

def _basis(axis):
    """Orthonormal (u, v) perpendicular to the unit vector `axis`."""
    a = np.asarray(axis, np.float64)
    h = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 0.0, 1.0])
    u = np.cross(a, h)
    u /= np.linalg.norm(u)
    v = np.cross(a, u)
    return u, v


def rot_x(deg):
    t = math.radians(deg)
    c, s = math.cos(t), math.sin(t)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]], np.float64)


def rot_y(deg):
    t = math.radians(deg)
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]], np.float64)


class Box:
    """Box with centre c and half extents h along the columns of R (local x, y, z)."""

    def __init__(self, center, half, R=None):
        self.c = np.asarray(center, np.float64)
        self.h = np.abs(np.asarray(half, np.float64))
        self.R = np.eye(3) if R is None else np.asarray(R, np.float64)

    def face_areas(self):
        hx, hy, hz = self.h
        a = np.array([hy * hz, hx * hz, hx * hy]) * 4.0
        return np.repeat(a, 2)  # -x, +x, -y, +y, -z, +z

    def area(self):
        return float(self.face_areas().sum())

    def sample(self, n, rng):
        fa = self.face_areas()
        face = rng.choice(6, size=n, p=fa / fa.sum())
        p = rng.uniform(-1.0, 1.0, size=(n, 3)) * self.h
        axis = face // 2
        sign = np.where(face % 2 == 0, -1.0, 1.0)
        p[np.arange(n), axis] = sign * self.h[axis]
        return self.c + p @ self.R.T

    def transformed(self, R, pivot):
        """This box rotated by R about `pivot`."""
        return Box(pivot + R @ (self.c - pivot), self.h, R @ self.R)


class Frustum:
    """Cylinder / cone frustum from p0 (radius r0) to p1 (radius r1); caps optional."""

    def __init__(self, p0, p1, r0, r1=None, cap0=True, cap1=True):
        self.p0 = np.asarray(p0, np.float64)
        self.p1 = np.asarray(p1, np.float64)
        self.r0 = float(r0)
        self.r1 = float(r0 if r1 is None else r1)
        self.cap0, self.cap1 = cap0, cap1
        d = self.p1 - self.p0
        self.len = float(np.linalg.norm(d))
        self.axis = d / self.len
        self.u, self.v = _basis(self.axis)

    def parts_area(self):
        slant = math.hypot(self.len, self.r0 - self.r1)
        lat = math.pi * (self.r0 + self.r1) * slant
        return np.array([lat, math.pi * self.r0 ** 2 if self.cap0 else 0.0,
                         math.pi * self.r1 ** 2 if self.cap1 else 0.0])

    def area(self):
        return float(self.parts_area().sum())

    def sample(self, n, rng):
        pa = self.parts_area()
        which = rng.choice(3, size=n, p=pa / pa.sum())
        out = np.empty((n, 3))
        th = rng.uniform(0.0, 2 * math.pi, size=n)
        ring = np.cos(th)[:, None] * self.u + np.sin(th)[:, None] * self.v
        # Lateral: position s along the axis with density ∝ r(s) = r0 + (r1 - r0) s.
        m = which == 0
        q = rng.uniform(size=int(m.sum()))
        a, b = self.r1 - self.r0, self.r0
        if abs(a) < 1e-12:
            s = q
        else:  # solve b s + a s^2 / 2 = q (b + a / 2)
            tot = b + a / 2.0
            s = (-b + np.sqrt(np.maximum(b * b + 2 * a * q * tot, 0.0))) / a
        r = self.r0 + a * s
        out[m] = self.p0 + (s * self.len)[:, None] * self.axis + r[:, None] * ring[m]
        for k, (p, rad) in ((1, (self.p0, self.r0)), (2, (self.p1, self.r1))):
            m = which == k
            rr = rad * np.sqrt(rng.uniform(size=int(m.sum())))
            out[m] = p + rr[:, None] * ring[m]
        return out


class Cap:
    """Spherical cap shell: the part of a sphere (centre c, radius R) above polar angle
    theta_max measured from `up`; a dome shade of bottom radius rb and height h has
    R = (rb^2 + h^2) / (2h)."""

    def __init__(self, center, R, cos_max, up=(0, 1, 0)):
        self.c = np.asarray(center, np.float64)
        self.R = float(R)
        self.cos_max = float(cos_max)
        self.up = np.asarray(up, np.float64)
        self.u, self.v = _basis(self.up)

    @staticmethod
    def dome(bottom_center, rb, h):
        R = (rb * rb + h * h) / (2 * h)
        c = np.asarray(bottom_center, np.float64) + np.array([0.0, h - R, 0.0])
        return Cap(c, R, (R - h) / R)

    def area(self):
        return 2 * math.pi * self.R ** 2 * (1 - self.cos_max)

    def sample(self, n, rng):
        ct = rng.uniform(self.cos_max, 1.0, size=n)
        st = np.sqrt(np.maximum(1 - ct * ct, 0.0))
        ph = rng.uniform(0, 2 * math.pi, size=n)
        d = (ct[:, None] * self.up + (st * np.cos(ph))[:, None] * self.u + (st * np.sin(ph))[:, None] * self.v)
        return self.c + self.R * d


class Sphere(Cap):
    def __init__(self, center, R):
        super().__init__(center, R, -1.0)


# ---------------------------------------------------------------------------------------------
# Shapes: a category, a parameter dict and the list of (primitive, part name).

class Shape:
    def __init__(self, category, params, prims):
        self.category = category
        self.params = params
        self.prims = prims  # [(primitive, part name)]

    def part_names(self):
        return sorted({p for _, p in self.prims}, key=lambda p: PARTS[self.category].index(p))

    def area(self, part=None):
        return sum(pr.area() for pr, p in self.prims if part is None or p == part)

    def sample(self, n, rng, part=None):
        """n area-uniform points (ShapeTalk frame, unnormalised) and their labels."""
        prims = [(pr, p) for pr, p in self.prims if part is None or p == part]
        areas = np.array([pr.area() for pr, _ in prims])
        counts = rng.multinomial(n, areas / areas.sum())
        pts, lab = [], []
        for (pr, p), k in zip(prims, counts):
            if k:
                pts.append(pr.sample(int(k), rng))
                lab.append(np.full(int(k), part_label(self.category, p), np.int64))
        pts = np.concatenate(pts)
        lab = np.concatenate(lab)
        perm = rng.permutation(n)
        return pts[perm], lab[perm]


def _u(rng, lo, hi):
    return float(rng.uniform(lo, hi))


# Attribute ranges (unnormalised units, roughly metres). An edit keeps its result inside.
RANGES = {
    "chair": {"leg_length": (0.18, 0.75), "leg_thickness": (0.018, 0.075), "seat_thickness": (0.015, 0.16),
              "back_height": (0.15, 0.85), "back_thickness": (0.015, 0.11)},
    "table": {"leg_length": (0.25, 0.9), "leg_thickness": (0.02, 0.1), "top_thickness": (0.015, 0.13)},
    "lamp": {"shade_scale": (0.5, 1.9), "tube_radius": (0.006, 0.05), "base_radius": (0.06, 0.3)},
}


def random_params(category, rng):
    if category == "chair":
        p = {
            "seat_width": _u(rng, 0.38, 0.6), "seat_depth": _u(rng, 0.36, 0.58),
            "seat_thickness": _u(rng, 0.025, 0.11),
            "leg_length": _u(rng, 0.28, 0.6), "leg_thickness": _u(rng, 0.022, 0.06),
            "leg_round": bool(rng.uniform() < 0.5), "leg_taper": _u(rng, 0.6, 1.0),
            "leg_splay": _u(rng, 0.0, 12.0) if rng.uniform() < 0.6 else 0.0,
            "leg_inset": _u(rng, 0.02, 0.07),
            "back_height": _u(rng, 0.25, 0.65), "back_thickness": _u(rng, 0.02, 0.08),
            "back_tilt": _u(rng, 0.0, 18.0),
            "back_style": str(rng.choice(["panel", "panel", "spindles", "frame"])),
            "spindles": int(rng.integers(3, 7)),
            "arms": bool(rng.uniform() < 0.3), "arm_height": _u(rng, 0.18, 0.3),
        }
        return p
    if category == "table":
        round_top = bool(rng.uniform() < 0.35)
        w = _u(rng, 0.6, 1.4)
        p = {
            "round": round_top,
            "top_width": w, "top_depth": w if round_top else _u(rng, 0.5, min(1.0, w)),
            "top_thickness": _u(rng, 0.025, 0.1),
            "leg_length": _u(rng, 0.4, 0.8), "leg_thickness": _u(rng, 0.03, 0.08),
            "leg_round": bool(rng.uniform() < 0.5),
            "pedestal": bool(round_top and rng.uniform() < 0.4),
            # legs at (+-f W/2, +-f D/2): inside the top, and for a round top inside its circle
            "leg_frac": _u(rng, 0.5, 0.66) if round_top else _u(rng, 0.55, 0.88),
            "support": str(rng.choice(["none", "none", "stretchers", "shelf"])),
            "support_height": _u(rng, 0.15, 0.45),  # fraction of the leg length above the floor
        }
        return p
    if category == "lamp":
        p = {
            "base_radius": _u(rng, 0.08, 0.2), "base_thickness": _u(rng, 0.015, 0.05),
            "base_square": bool(rng.uniform() < 0.25),
            "tube_length": _u(rng, 0.3, 1.2), "tube_radius": _u(rng, 0.008, 0.03),
            "shade_style": str(rng.choice(["cone", "dome", "cylinder"])),
            "shade_radius": _u(rng, 0.12, 0.28), "shade_height": _u(rng, 0.12, 0.3),
            "shade_top_ratio": _u(rng, 0.35, 0.75), "shade_scale": 1.0,
            "bulb": bool(rng.uniform() < 0.5), "bulb_radius": _u(rng, 0.025, 0.05),
        }
        return p
    raise ValueError("unknown category %r" % category)


def build(category, p):
    prims = []
    add = lambda pr, part: prims.append((pr, part))  # noqa: E731
    if category == "chair":
        # Seat top at y = 0; legs hang below, the back and arms rise above.
        W, D, ts = p["seat_width"], p["seat_depth"], p["seat_thickness"]
        add(Box([0, -ts / 2, 0], [W / 2, ts / 2, D / 2]), "seat")
        L, tl = p["leg_length"], p["leg_thickness"]
        top_y = -0.005  # legs reach up into the seat so a thinner or thicker seat leaves no gap
        bottom_y = -ts - L
        for sx in (-1, 1):
            for sz in (-1, 1):
                top = np.array([sx * (W / 2 - p["leg_inset"] - tl / 2), top_y, sz * (D / 2 - p["leg_inset"] - tl / 2)])
                off = (top_y - bottom_y) * math.tan(math.radians(p["leg_splay"]))
                bot = top + np.array([sx * off / math.sqrt(2), bottom_y - top_y, sz * off / math.sqrt(2)])
                if p["leg_round"]:
                    add(Frustum(bot, top, tl / 2 * p["leg_taper"], tl / 2), "leg")
                else:
                    axis = (top - bot) / np.linalg.norm(top - bot)
                    u, v = _basis(axis)
                    R = np.stack([u, axis, v], axis=1)
                    add(Box((top + bot) / 2, [tl / 2, np.linalg.norm(top - bot) / 2, tl / 2], R), "leg")
        hb, tb = p["back_height"], p["back_thickness"]
        zb = -D / 2 + tb / 2  # back at the rear edge of the seat
        pivot = np.array([0.0, 0.0, -D / 2])
        R = rot_x(-p["back_tilt"])  # leans backwards (towards -z)
        back = []
        if p["back_style"] == "panel":
            back.append(Box([0, hb / 2 - 0.005, zb], [W / 2, hb / 2, tb / 2]))
        else:
            post = min(0.06, W / 8)
            rail = min(0.09, hb / 4)
            for sx in (-1, 1):
                back.append(Box([sx * (W / 2 - post / 2), hb / 2 - 0.005, zb], [post / 2, hb / 2, tb / 2]))
            back.append(Box([0, hb - rail / 2, zb], [W / 2 - post, rail / 2, tb / 2]))
            if p["back_style"] == "spindles":
                k = p["spindles"]
                for i in range(k):
                    x = -W / 2 + post + (i + 0.5) * (W - 2 * post) / k
                    h = hb - rail
                    back.append(Frustum([x, -0.005, zb], [x, h, zb], tb * 0.3, cap0=False, cap1=False))
            else:  # frame: a second rail near the seat
                back.append(Box([0, rail / 2 + 0.05, zb], [W / 2 - post, rail / 3, tb / 2]))
        for b in back:
            if isinstance(b, Box):
                add(b.transformed(R, pivot), "back")
            else:
                add(Frustum(pivot + R @ (b.p0 - pivot), pivot + R @ (b.p1 - pivot), b.r0, b.r1, False, False), "back")
        if p["arms"]:
            ha, ta = p["arm_height"], 0.04
            for sx in (-1, 1):
                x = sx * (W / 2 + ta / 2)
                add(Box([x, ha / 2, D / 2 - 0.06], [ta / 2, ha / 2, ta / 2]), "arm")
                add(Box([x, ha + ta / 2, -0.02], [ta / 2 + 0.005, ta / 2, D / 2 - 0.02]), "arm")
    elif category == "table":
        W, D, tt = p["top_width"], p["top_depth"], p["top_thickness"]
        if p["round"]:
            add(Frustum([0, -tt, 0], [0, 0, 0], W / 2), "top")
        else:
            add(Box([0, -tt / 2, 0], [W / 2, tt / 2, D / 2]), "top")
        L, tl = p["leg_length"], p["leg_thickness"]
        top_y, bottom_y = -0.005, -tt - L
        if p["pedestal"]:
            r = tl * 0.9
            add(Frustum([0, bottom_y + 0.03, 0], [0, top_y, 0], r), "leg")
            add(Frustum([0, bottom_y, 0], [0, bottom_y + 0.03, 0], W * 0.3), "leg")
            legs = []
        else:
            # Leg positions do not depend on the top's shape, so a top-shape edit keeps them.
            lx, lz = p["leg_frac"] * W / 2 - tl / 2, p["leg_frac"] * D / 2 - tl / 2
            legs = [np.array([sx * lx, 0, sz * lz]) for sx in (-1, 1) for sz in (-1, 1)]
            for c in legs:
                if p["leg_round"]:
                    add(Frustum([c[0], bottom_y, c[2]], [c[0], top_y, c[2]], tl / 2), "leg")
                else:
                    add(Box([c[0], (top_y + bottom_y) / 2, c[2]], [tl / 2, (top_y - bottom_y) / 2, tl / 2]), "leg")
        if legs and p["support"] != "none":
            ys = bottom_y + p["support_height"] * p["support_ref_length"] if "support_ref_length" in p else \
                bottom_y + p["support_height"] * L
            if p["support"] == "stretchers":
                s = tl * 0.45
                for a, b in ((0, 1), (2, 3), (0, 2), (1, 3)):
                    ca, cb = legs[a], legs[b]
                    mid = (ca + cb) / 2
                    half = np.abs(cb - ca) / 2
                    add(Box([mid[0], ys, mid[2]], [max(half[0], s), s, max(half[2], s)]), "support")
            else:
                add(Box([0, ys, 0], [abs(legs[0][0]), 0.012, abs(legs[0][2])]), "support")
    elif category == "lamp":
        rb, tbs = p["base_radius"], p["base_thickness"]
        if p["base_square"]:
            add(Box([0, tbs / 2, 0], [rb, tbs / 2, rb]), "base")
        else:
            add(Frustum([0, 0, 0], [0, tbs, 0], rb, rb * 0.92), "base")
        Lt, rt = p["tube_length"], p["tube_radius"]
        y_top = tbs + Lt
        add(Frustum([0, tbs - 0.003, 0], [0, y_top, 0], rt, cap0=False), "tube")
        s = p["shade_scale"]
        rs, hs = p["shade_radius"] * s, p["shade_height"] * s
        y0, y1 = y_top - 0.75 * hs, y_top + 0.25 * hs  # scaled about the tube top
        if p["shade_style"] == "cone":
            add(Frustum([0, y0, 0], [0, y1, 0], rs, rs * p["shade_top_ratio"], cap0=False, cap1=False), "shade")
        elif p["shade_style"] == "cylinder":
            add(Frustum([0, y0, 0], [0, y1, 0], rs * 0.85, cap0=False, cap1=True), "shade")
        else:
            add(Cap.dome([0, y0, 0], rs, hs), "shade")
        if p["bulb"]:
            add(Sphere([0, y_top + 0.6 * p["bulb_radius"] * s, 0], p["bulb_radius"] * s), "bulb")
    return Shape(category, p, prims)


def random_shape(category, rng):
    return build(category, random_params(category, rng))


# ---------------------------------------------------------------------------------------------
# Frames and sampling

def shapetalk_to_pointe(p):
    """P = (-z, x, y) (BlendedPC PointCloud.load_shapetalk)."""
    p = np.asarray(p)
    return np.stack([-p[..., 2], p[..., 0], p[..., 1]], axis=-1)


def pointe_to_shapetalk(P):
    P = np.asarray(P)
    return np.stack([P[..., 1], P[..., 2], -P[..., 0]], axis=-1)


def bbox_normalization(pts, radius=SHAPETALK_RADIUS):
    """(centre, scale): bbox centre to the origin, largest radius to `radius`
    (io::unit_sphere_normalization with Centering::BoundingBox, x kShapeTalkRadius)."""
    c = (pts.max(0) + pts.min(0)) / 2
    r = np.linalg.norm(pts - c, axis=1).max()
    return c, radius / r


def apply_norm(pts, norm):
    c, s = norm
    return (pts - c) * s


def fps(points, k, start=0):
    """Farthest point sampling (io::farthest_point_sample semantics: start index, then the
    farthest from the chosen set, first on ties); returns indices."""
    n = len(points)
    if n <= k:
        return np.arange(n)
    x, y, z = (np.ascontiguousarray(c, np.float64) for c in np.asarray(points).T)
    idx = np.empty(k, np.int64)
    idx[0] = start
    d = (x - x[start]) ** 2 + (y - y[start]) ** 2 + (z - z[start]) ** 2
    a, b = np.empty(n), np.empty(n)
    for i in range(1, k):
        j = int(d.argmax())
        idx[i] = j
        np.subtract(x, x[j], out=a)
        np.multiply(a, a, out=a)
        np.subtract(y, y[j], out=b)
        np.multiply(b, b, out=b)
        np.add(a, b, out=a)
        np.subtract(z, z[j], out=b)
        np.multiply(b, b, out=b)
        np.add(a, b, out=a)
        np.minimum(d, a, out=d)
    return idx


def yaw_angle(rng, mode):
    if mode == "none":
        return 0.0
    if mode == "full":
        return _u(rng, 0.0, 360.0)
    # quarter turns with a small jitter
    return 90.0 * int(rng.integers(0, 4)) + _u(rng, -10.0, 10.0)


# ---------------------------------------------------------------------------------------------
# Edits and prompts

# attribute -> (category, part, parameter, how): "mul" scales the parameter by a factor
# drawn from the ranges below; "choice" switches a style.
ATTRIBUTES = {
    "chair_leg_length": ("chair", "leg", "leg_length", "mul"),
    "chair_leg_thickness": ("chair", "leg", "leg_thickness", "mul"),
    "seat_thickness": ("chair", "seat", "seat_thickness", "mul"),
    "back_height": ("chair", "back", "back_height", "mul"),
    "back_thickness": ("chair", "back", "back_thickness", "mul"),
    "table_leg_length": ("table", "leg", "leg_length", "mul"),
    "table_leg_thickness": ("table", "leg", "leg_thickness", "mul"),
    "top_thickness": ("table", "top", "top_thickness", "mul"),
    "top_shape": ("table", "top", "round", "choice"),
    "shade_size": ("lamp", "shade", "shade_scale", "mul"),
    "tube_thickness": ("lamp", "tube", "tube_radius", "mul"),
    "base_size": ("lamp", "base", "base_radius", "mul"),
    "shade_shape": ("lamp", "shade", "shade_style", "choice"),
}
# Factor ranges of "mul" edits: (decrease range, increase range).
FACTORS = {
    "leg_length": ((0.45, 0.7), (1.4, 1.9)),
    "leg_thickness": ((0.4, 0.65), (1.5, 2.2)),
    "seat_thickness": ((0.3, 0.55), (1.8, 3.0)),
    "back_height": ((0.45, 0.7), (1.4, 1.9)),
    "back_thickness": ((0.35, 0.6), (1.7, 2.6)),
    "top_thickness": ((0.3, 0.55), (1.8, 3.0)),
    "shade_scale": ((0.55, 0.75), (1.35, 1.75)),
    "tube_radius": ((0.35, 0.6), (1.7, 2.6)),
    "base_radius": ((0.55, 0.75), (1.35, 1.7)),
}

# Words per (attribute, direction); the first is the canonical one used by the evaluation.
ADJECTIVES = {
    ("leg_length", -1): ["shorter", "short", "less tall"],
    ("leg_length", +1): ["longer", "taller", "long", "tall"],
    ("leg_thickness", -1): ["thinner", "skinnier", "thin", "slimmer"],
    ("leg_thickness", +1): ["thicker", "wider", "thick", "chunkier"],
    ("seat_thickness", -1): ["thinner", "thin", "slimmer"],
    ("seat_thickness", +1): ["thicker", "thick", "chunkier"],
    ("back_height", -1): ["shorter", "lower", "short"],
    ("back_height", +1): ["taller", "higher", "tall"],
    ("back_thickness", -1): ["thinner", "thin", "slimmer"],
    ("back_thickness", +1): ["thicker", "thick", "chunkier"],
    ("top_thickness", -1): ["thinner", "thin", "slimmer"],
    ("top_thickness", +1): ["thicker", "thick", "chunkier"],
    ("shade_scale", -1): ["smaller", "narrower", "small", "little"],
    ("shade_scale", +1): ["larger", "bigger", "wider", "large", "big"],
    ("tube_radius", -1): ["thinner", "skinnier", "thin", "slimmer"],
    ("tube_radius", +1): ["thicker", "wider", "thick", "chunkier"],
    ("base_radius", -1): ["smaller", "narrower", "small", "little"],
    ("base_radius", +1): ["larger", "bigger", "wider", "large", "big"],
    ("round", True): ["round", "circular"],
    ("round", False): ["square", "rectangular"],
    ("shade_style", "cone"): ["conical", "cone shaped", "tapered"],
    ("shade_style", "dome"): ["domed", "dome shaped", "rounded"],
    ("shade_style", "cylinder"): ["cylindrical", "straight", "drum shaped"],
}
# Part nouns: (plural?, nouns). All resolve to the part in src/segment/parts.cpp.
NOUNS = {
    ("chair", "leg"): (True, ["legs"]),
    ("chair", "seat"): (False, ["seat"]),
    ("chair", "back"): (False, ["back", "backrest"]),
    ("table", "leg"): (True, ["legs"]),
    ("table", "top"): (False, ["top", "tabletop"]),
    ("lamp", "shade"): (False, ["shade", "lampshade"]),
    ("lamp", "tube"): (False, ["tube", "pole", "stem"]),
    ("lamp", "base"): (False, ["base", "stand"]),
}
CATEGORY_NOUNS = {"chair": ["chair"], "table": ["table", "desk"], "lamp": ["lamp"]}
PLURAL_TEMPLATES = ["the target has {adj} {noun}", "{adj} {noun}", "a {cat} with {adj} {noun}",
                    "the {noun} are {adj}", "the target {cat} has {adj} {noun}", "its {noun} are {adj}",
                    "the {cat} has {adj} {noun}", "make the {noun} {adj}", "{noun} that are {adj}"]
SINGULAR_TEMPLATES = ["the target has a {adj} {noun}", "a {adj} {noun}", "a {cat} with a {adj} {noun}",
                      "the {noun} is {adj}", "the target {cat} has a {adj} {noun}", "its {noun} is {adj}",
                      "the {cat} has a {adj} {noun}", "make the {noun} {adj}", "{adj} {noun}"]
COPY_PROMPT = "COPY"  # include/blendedpc/edit/pipeline.hpp copy_prompt


def _article(adj):
    return "an" if adj[0] in "aeiou" else "a"


def render_prompt(template, adj, noun, cat):
    s = template.format(adj=adj, noun=noun, cat=cat)
    return s.replace("a " + adj, _article(adj) + " " + adj) if (" a " + adj) in (" " + s) else s


def prompts_for(category, part, key, direction):
    """Every phrasing of one (attribute key, direction)."""
    plural, nouns = NOUNS[(category, part)]
    out = []
    for t in (PLURAL_TEMPLATES if plural else SINGULAR_TEMPLATES):
        for adj in ADJECTIVES[(key, direction)]:
            for noun in nouns:
                for cat in CATEGORY_NOUNS[category]:
                    p = render_prompt(t, adj, noun, cat)
                    if p not in out:
                        out.append(p)
    return out


def canonical_prompt(category, part, key, direction):
    plural, nouns = NOUNS[(category, part)]
    t = PLURAL_TEMPLATES[0] if plural else SINGULAR_TEMPLATES[0]
    return render_prompt(t, ADJECTIVES[(key, direction)][0], nouns[0], category)


def random_prompt(rng, category, part, key, direction):
    plural, nouns = NOUNS[(category, part)]
    t = (PLURAL_TEMPLATES if plural else SINGULAR_TEMPLATES)[int(rng.integers(0, 9))]
    adjs = ADJECTIVES[(key, direction)]
    # The first (comparative) adjective half of the time: it is the ShapeTalk style.
    adj = adjs[0] if rng.uniform() < 0.5 else adjs[int(rng.integers(0, len(adjs)))]
    noun = nouns[int(rng.integers(0, len(nouns)))]
    cats = CATEGORY_NOUNS[category]
    return render_prompt(t, adj, noun, cats[int(rng.integers(0, len(cats)))])


def prompt_corpus():
    """Every prompt the generator can produce, plus COPY and the demo's "shorter legs"."""
    out = [COPY_PROMPT]
    for attr, (cat, part, key, how) in ATTRIBUTES.items():
        dirs = (-1, +1) if how == "mul" else [d for (k, d) in ADJECTIVES if k == key]
        for d in dirs:
            out += prompts_for(cat, part, key, d)
    seen, uniq = set(), []
    for p in out + ["shorter legs"]:
        if p not in seen:
            seen.add(p)
            uniq.append(p)
    return uniq


# Our own copy of the C++ prompt -> part rule for these three categories (words, plural
# stripping, synonym tables of src/segment/parts.cpp): checks that every prompt names its part.
_SYNONYMS = {
    "chair": {"leg": ["leg", "foot", "legged", "wheel", "swivel", "footrest", "roller", "caster", "castor", "legless"],
              "arm": ["arm", "handle", "armrest", "cupholder", "armless", "armed"],
              "seat": ["seat", "base", "apron", "sit", "seating", "sitting", "seater", "cushion"],
              "back": ["back", "backrest", "backed", "backing", "backside", "backboard", "backpiece", "slat", "slit",
                       "slot", "bar", "head", "headrest", "backless"]},
    "table": {"top": ["top", "tabletop", "apron", "surface", "skirt"],
              "leg": ["leg", "foot", "footrest", "stretcher", "base", "pedestal", "legged"],
              "support": ["support"]},
    "lamp": {"shade": ["shade", "lampshade", "top", "head"],
             "tube": ["tube", "leg", "rod", "arm", "neck", "pole", "strut", "body", "column", "stem", "stalk"],
             "base": ["base", "stand", "foot"],
             "bulb": ["bulb", "lightbulb", "light", "canopy", "pendant"]},
}


def _singulars(w):
    out = [w]
    if w.endswith("es") and len(w) > 2:
        out += [w[:-1], w[:-2]]
    elif w.endswith("s") and len(w) > 1 and not w.endswith(("ss", "us", "is")):
        out.append(w[:-1])
    return out


def parts_named(category, prompt):
    words, cur = [], ""
    for ch in prompt:
        if ch.isalpha():
            cur += ch.lower()
        elif cur:
            words.append(cur)
            cur = ""
    if cur:
        words.append(cur)
    found = []
    for w in words:
        for c in _singulars(w):
            hit = c if c in PARTS[category] else next((p for p, ws in _SYNONYMS[category].items() if c in ws), None)
            if hit:
                if hit not in found:
                    found.append(hit)
                break
    return found


def _edit_params(ps, key, how, direction, rng, category):
    pt = dict(ps)
    if how == "mul":
        lo, hi = FACTORS[key][0 if direction < 0 else 1]
        f = _u(rng, lo, hi)
        v = ps[key] * f
        rlo, rhi = RANGES[category].get(key, (-np.inf, np.inf))
        pt[key] = float(np.clip(v, rlo, rhi))
    else:
        pt[key] = direction
    return pt


def _choice_targets(ps, key):
    if key == "round":
        return [not ps["round"]]
    return [s for s in ("cone", "dome", "cylinder") if s != ps[key]]


def make_pair(rng, category=None, attribute=None, direction=None, n_dense=2048, yaw="quarter", max_tries=20,
              n_part=1024, with_target=True):
    """A random edit pair. Returns a dict with, in the SOURCE's normalisation (ShapeTalk frame,
    bbox centre at the origin, radius 0.4):
      source_points, source_labels [n_dense]  dense samples of the source,
      target_part_points [n_part]             dense samples of the target's edited part,
      target_points, target_labels            dense samples of the whole target (with_target),
      category, attribute, part, label, key, direction, prompt, source_params, target_params,
      yaw, norm (centre, scale of the unnormalised, yawed shape).
    `direction` is -1/+1 for "mul" attributes, the new style for "choice" ones."""
    attrs = [a for a, v in ATTRIBUTES.items() if category is None or v[0] == category]
    for _ in range(max_tries):
        attr = attribute or attrs[int(rng.integers(0, len(attrs)))]
        cat, part, key, how = ATTRIBUTES[attr]
        ps = random_params(cat, rng)
        if cat == "table" and key == "round":
            ps["pedestal"] = False
            if not ps["round"]:  # square -> round: the legs must also fit inside the circle
                W, D = ps["top_width"], ps["top_depth"]
                ps["leg_frac"] = min(ps["leg_frac"], 0.92 * W / math.hypot(W, D))
        if how == "mul":
            d = direction if direction is not None else (-1 if rng.uniform() < 0.5 else 1)
        else:
            opts = _choice_targets(ps, key)
            d = direction if direction is not None else opts[int(rng.integers(0, len(opts)))]
            if d == ps[key]:
                continue
        pt = _edit_params(ps, key, how, d, rng, cat)
        if how == "mul" and abs(pt[key] - ps[key]) < 0.2 * ps[key]:
            continue  # clipped by the range: not a real change
        if cat == "table":  # stretchers / shelf stay within both leg lengths
            ref = min(ps["leg_length"], pt["leg_length"])
            ps["support_ref_length"] = pt["support_ref_length"] = ref
        src, tgt = build(cat, ps), build(cat, pt)
        if part not in src.part_names() or part not in tgt.part_names():
            continue
        ang = yaw_angle(rng, yaw)
        R = rot_y(ang)
        sp, sl = src.sample(n_dense, rng)
        sp = sp @ R.T
        norm = bbox_normalization(sp)
        sp = apply_norm(sp, norm)
        tpp, _ = tgt.sample(n_part, rng, part=part)
        tpp = apply_norm(tpp @ R.T, norm)
        if max(np.abs(tpp).max(), np.abs(sp).max()) > RAW_LIMIT:
            continue  # the target would leave the clamped box of the sampler
        tp = tl = None
        if with_target:
            tp, tl = tgt.sample(n_dense, rng)
            tp = apply_norm(tp @ R.T, norm).astype(np.float32)
        prompt = random_prompt(rng, cat, part, key, d)
        return {"category": cat, "attribute": attr, "part": part, "label": part_label(cat, part), "key": key,
                "direction": d, "prompt": prompt, "source_params": ps, "target_params": pt, "yaw": ang,
                "norm": (norm[0].tolist(), float(norm[1])),
                "source_points": sp.astype(np.float32), "source_labels": sl,
                "target_points": tp, "target_labels": tl,
                "target_part_points": tpp.astype(np.float32)}
    raise RuntimeError("could not make a valid %s pair in %d tries" % (attribute or category, max_tries))


# ---------------------------------------------------------------------------------------------
# Signed distances of the primitives (the SDF model's training target). Negative inside. Boxes,
# closed frustums and spheres are solids (exact SDF); open frustums (shades, back slats) and dome
# caps are surfaces of no thickness, taken as shells of half-thickness SHELL_HALF_THICKNESS in the
# normalised frame (exact distance to the surface minus it).

SHELL_HALF_THICKNESS = 0.004


def _seg_dist2(px, py, ax, ay, bx, by):
    """Squared distance of 2-D points (px, py) to the segment a-b."""
    dx, dy = bx - ax, by - ay
    L2 = dx * dx + dy * dy
    t = np.clip(((px - ax) * dx + (py - ay) * dy) / L2, 0.0, 1.0) if L2 > 0 else np.zeros_like(px)
    return (px - ax - t * dx) ** 2 + (py - ay - t * dy) ** 2


def box_sdf(b, q):
    loc = np.abs((q - b.c) @ b.R) - b.h
    out = np.linalg.norm(np.maximum(loc, 0.0), axis=1)
    return out + np.minimum(loc.max(axis=1), 0.0)


def frustum_distance(f, q):
    """(unsigned distance to the surface [n], solid) in the frustum's (radius, axial) half-plane."""
    v = q - f.p0
    z = v @ f.axis
    rho = np.linalg.norm(v - z[:, None] * f.axis, axis=1)
    d2 = _seg_dist2(rho, z, f.r0, 0.0, f.r1, f.len)
    if f.cap0:
        d2 = np.minimum(d2, _seg_dist2(rho, z, 0.0, 0.0, f.r0, 0.0))
    if f.cap1:
        d2 = np.minimum(d2, _seg_dist2(rho, z, 0.0, f.len, f.r1, f.len))
    d = np.sqrt(d2)
    if f.cap0 and f.cap1:
        inside = (z >= 0) & (z <= f.len) & (rho <= f.r0 + (f.r1 - f.r0) * np.clip(z / f.len, 0, 1))
        return np.where(inside, -d, d), True
    return d, False


def cap_distance(c, q):
    v = q - c.c
    r = np.linalg.norm(v, axis=1)
    if c.cos_max <= -1.0:  # a whole sphere: a solid
        return r - c.R, True
    h = v @ c.up
    rho = np.sqrt(np.maximum(r * r - h * h, 0.0))
    cos_t = np.where(r > 0, h / np.maximum(r, 1e-300), 1.0)
    sin_m = math.sqrt(max(0.0, 1 - c.cos_max ** 2))
    rim = np.hypot(rho - c.R * sin_m, h - c.R * c.cos_max)
    return np.where(cos_t >= c.cos_max, np.abs(r - c.R), rim), False


def shape_sdf(shape, q, scale, shell=SHELL_HALF_THICKNESS):
    """Signed distance of the union of a Shape's primitives at q [n, 3] (the shape's own frame),
    in units of `scale` x the shape's (the normalised frame): min over the primitives."""
    best = np.full(len(q), np.inf)
    for pr, _ in shape.prims:
        if isinstance(pr, Box):
            d = box_sdf(pr, q) * scale
        else:
            d, solid = frustum_distance(pr, q) if isinstance(pr, Frustum) else cap_distance(pr, q)
            d = d * scale if solid else d * scale - shell
        best = np.minimum(best, d)
    return best


def sample_shape_sdf(rng, category, n_dense=2048, yaw="quarter"):
    """sample_shape's draw (the same points for the same rng) and sdf(q): q [n, 3] in the same
    normalised ShapeTalk frame -> signed distances [n] (negative inside)."""
    s = random_shape(category, rng)
    pts, lab = s.sample(n_dense, rng)
    R = rot_y(yaw_angle(rng, yaw))
    pts = pts @ R.T
    c, sc = bbox_normalization(pts)
    pts = apply_norm(pts, (c, sc))

    def sdf(q):
        return shape_sdf(s, (np.asarray(q, np.float64) / sc + c) @ R, sc)  # back to the shape's frame
    return pts.astype(np.float32), lab, s.params, sdf


def sample_shape(rng, category, n_dense=2048, yaw="quarter"):
    """One normalised shape: (points [n_dense, 3] ShapeTalk frame, labels, params)."""
    s = random_shape(category, rng)
    pts, lab = s.sample(n_dense, rng)
    pts = pts @ rot_y(yaw_angle(rng, yaw)).T
    pts = apply_norm(pts, bbox_normalization(pts))
    return pts.astype(np.float32), lab, s.params


def model_points(pair_or_points, n_points, rng=None, start=None):
    """FPS of dense points to the model's N (the engine: FPS to 4096, then to N)."""
    pts = pair_or_points
    if start is None:
        start = int(rng.integers(0, len(pts))) if rng is not None else 0
    return fps(pts, n_points, start)


def training_example(pair, n_points, rng):
    """(source [N,3], target [N,3], mask [N] bool) in the ShapeTalk frame: source = FPS of the
    dense source; target = source with the part's points replaced by an FPS of the target's
    part (same count), so kept points correspond index by index (the blending assumption,
    BlendedPC k_diffusion.py)."""
    idx = model_points(pair["source_points"], n_points, rng)
    src = pair["source_points"][idx]
    mask = pair["source_labels"][idx] == pair["label"]
    tgt = src.copy()
    m = int(mask.sum())
    if m:
        tpp = pair["target_part_points"]
        j = fps(tpp, m, int(rng.integers(0, len(tpp))))
        tgt[mask] = tpp[j]
    return src, tgt, mask


# ---------------------------------------------------------------------------------------------
# Measurements (ShapeTalk frame, Y up): the attribute of a part from its points alone.

def _extent(v, lo=2.0, hi=98.0):
    return float(np.percentile(v, hi) - np.percentile(v, lo)) if len(v) else 0.0


def _radial(p):
    if len(p) == 0:
        return 0.0
    c = np.median(p[:, [0, 2]], axis=0)
    return float(np.mean(np.linalg.norm(p[:, [0, 2]] - c, axis=1)))


MEASURES = {
    # key -> (description, function of the part's points)
    "leg_length": ("vertical extent of the leg points (2-98th percentile)", lambda p: _extent(p[:, 1])),
    "seat_thickness": ("vertical extent of the seat points", lambda p: _extent(p[:, 1])),
    "back_height": ("vertical extent of the back points", lambda p: _extent(p[:, 1])),
    "top_thickness": ("vertical extent of the top points", lambda p: _extent(p[:, 1])),
    "shade_scale": ("mean horizontal distance of the shade points from their axis", _radial),
    "tube_radius": ("mean horizontal distance of the tube points from their axis", _radial),
    "base_radius": ("mean horizontal distance of the base points from their axis", _radial),
}
# The evaluation's attribute pairs (evaluate.py: a pair passes when both directions do).
EVAL_ATTRIBUTES = ["chair_leg_length", "table_leg_length", "seat_thickness", "back_height", "top_thickness",
                   "shade_size", "tube_thickness", "base_size"]


# ---------------------------------------------------------------------------------------------
# Files

PART_COLORS = np.array([[230, 80, 60], [60, 140, 230], [90, 190, 90], [240, 190, 50]], np.uint8)


def write_ply(path, pts, labels=None, colors=None):
    pts = np.asarray(pts, np.float32)
    n = len(pts)
    if colors is None and labels is not None:
        colors = PART_COLORS[np.asarray(labels) % len(PART_COLORS)]
    with open(path, "wb") as f:
        head = ["ply", "format binary_little_endian 1.0", "element vertex %d" % n,
                "property float x", "property float y", "property float z"]
        if colors is not None:
            head += ["property uchar red", "property uchar green", "property uchar blue"]
        if labels is not None:
            head += ["property int label"]
        f.write(("\n".join(head + ["end_header"]) + "\n").encode())
        dt = [("x", "<f4"), ("y", "<f4"), ("z", "<f4")]
        if colors is not None:
            dt += [("r", "u1"), ("g", "u1"), ("b", "u1")]
        if labels is not None:
            dt += [("l", "<i4")]
        a = np.empty(n, dtype=dt)
        a["x"], a["y"], a["z"] = pts[:, 0], pts[:, 1], pts[:, 2]
        if colors is not None:
            a["r"], a["g"], a["b"] = colors[:, 0], colors[:, 1], colors[:, 2]
        if labels is not None:
            a["l"] = labels
        f.write(a.tobytes())


def write_npz(path, pts, labels, category):
    """ShapeTalk layout (`pointcloud` [N,3] float32, Y up) plus `labels` [N] int32 in the
    category's part order (the part names go to the .json beside it: the engine's NPZ reader
    takes numeric arrays only)."""
    np.savez(path, pointcloud=np.asarray(pts, np.float32), labels=np.asarray(labels, np.int32))


def rng_for(seed, index, stream=0):
    """The generator of sample `index` of run `seed` (independent streams)."""
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence([int(seed), int(stream), int(index)])))


def _jsonable(d):
    return {k: (v if not isinstance(v, (np.floating, np.integer, np.bool_)) else v.item()) for k, v in d.items()}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    d = sub.add_parser("dump", help="write random shapes as PLY + NPZ")
    d.add_argument("--out", required=True)
    d.add_argument("--category", default="all", choices=CATEGORIES + ["all"])
    d.add_argument("--count", type=int, default=4)
    d.add_argument("--seed", type=int, default=0)
    d.add_argument("--points", type=int, default=4096)
    d.add_argument("--yaw", default="none", choices=["none", "quarter", "full"])
    q = sub.add_parser("pairs", help="write edit pairs (source/target PLY + pairs.json)")
    q.add_argument("--out", required=True)
    q.add_argument("--attribute", default="", choices=[""] + list(ATTRIBUTES))
    q.add_argument("--count", type=int, default=4)
    q.add_argument("--seed", type=int, default=0)
    q.add_argument("--points", type=int, default=4096)
    q.add_argument("--yaw", default="none", choices=["none", "quarter", "full"])
    sub.add_parser("prompts", help="print the prompt corpus")
    c = sub.add_parser("check", help="self-checks: determinism, areas, prompts name their parts")
    c.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)

    if a.cmd == "prompts":
        for p in prompt_corpus():
            print(p)
        return 0
    if a.cmd == "check":
        return self_check(a.seed)
    os.makedirs(a.out, exist_ok=True)
    if a.cmd == "dump":
        cats = CATEGORIES if a.category == "all" else [a.category]
        for cat in cats:
            for i in range(a.count):
                rng = rng_for(a.seed, i, stream=10 + CATEGORIES.index(cat))
                pts, lab, params = sample_shape(rng, cat, a.points, a.yaw)
                base = os.path.join(a.out, "%s-%03d" % (cat, i))
                write_ply(base + ".ply", pts, lab)
                write_npz(base + ".npz", pts, lab, cat)
                with open(base + ".json", "w") as f:
                    json.dump({"category": cat, "parts": PARTS[cat], "params": _jsonable(params)}, f, indent=1)
                print("wrote %s.{ply,npz,json}" % base)
    else:
        meta = []
        for i in range(a.count):
            rng = rng_for(a.seed, i, stream=20)
            pr = make_pair(rng, attribute=a.attribute or None, n_dense=a.points, yaw=a.yaw)
            base = os.path.join(a.out, "pair-%03d" % i)
            write_ply(base + "-source.ply", pr["source_points"], pr["source_labels"])
            write_ply(base + "-target.ply", pr["target_points"], pr["target_labels"])
            meta.append({k: (_jsonable(v) if isinstance(v, dict) else v) for k, v in pr.items()
                         if not isinstance(v, np.ndarray)})
            print("%s: %s (%s)" % (base, pr["prompt"], pr["attribute"]))
        with open(os.path.join(a.out, "pairs.json"), "w") as f:
            json.dump(meta, f, indent=1, default=str)
    return 0


def self_check(seed):
    ok = True
    # Areas: Monte-Carlo check of the samplers' area formulas is implicit; check uniformity
    # of a frustum's lateral samples against the analytic share of the lower half.
    rng = rng_for(seed, 0, 99)
    f = Frustum([0, 0, 0], [0, 1, 0], 0.5, 0.1, cap0=False, cap1=False)
    p = f.sample(200000, rng)
    share = float(np.mean(p[:, 1] < 0.5))
    want = (0.5 * 0.5 + (0.1 - 0.5) * 0.25 / 2) / ((0.5 + 0.1) / 2)  # ∫0^.5 r / ∫0^1 r
    print("frustum lower-half share %.4f (analytic %.4f)" % (share, want))
    ok &= abs(share - want) < 0.01
    cap = Cap.dome([0, 0, 0], 0.3, 0.1)
    pc = cap.sample(1000, rng)
    print("dome: y in [%.4f, %.4f] (0, 0.1), bottom radius %.4f (0.3)"
          % (pc[:, 1].min(), pc[:, 1].max(), np.linalg.norm(pc[:, [0, 2]], axis=1).max()))
    ok &= abs(pc[:, 1].min()) < 0.005 and abs(pc[:, 1].max() - 0.1) < 0.005
    # Determinism
    a1 = make_pair(rng_for(seed, 5, 20))
    a2 = make_pair(rng_for(seed, 5, 20))
    same = np.array_equal(a1["source_points"], a2["source_points"]) and a1["prompt"] == a2["prompt"]
    print("determinism: %s" % same)
    ok &= same
    # Every prompt names exactly its part (through the C++ rule, re-implemented above).
    bad = 0
    for attr, (cat, part, key, how) in ATTRIBUTES.items():
        dirs = (-1, 1) if how == "mul" else [d for (k, d) in ADJECTIVES if k == key]
        for dd in dirs:
            for pr in prompts_for(cat, part, key, dd):
                got = parts_named(cat, pr)
                if got[:1] != [part]:
                    print("  prompt %r (%s) names %s, expected %s first" % (pr, cat, got, part))
                    bad += 1
    print("prompts: %d in the corpus, %d naming the wrong part" % (len(prompt_corpus()), bad))
    ok &= bad == 0
    # Pairs: unchanged parts identical, radius, limits
    worst = 0.0
    for i in range(60):
        pr = make_pair(rng_for(seed, i, 21))
        r = np.linalg.norm(pr["source_points"], axis=1).max()
        worst = max(worst, abs(r - SHAPETALK_RADIUS))
    print("source radius: max |r - 0.4| = %.2e" % worst)
    ok &= worst < 1e-5
    print("check: %s" % ("ok" if ok else "FAILED"))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())

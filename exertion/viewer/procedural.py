"""Faces built by code, one per sample participant (their videos).

The skin is one latitude/longitude sheet over a head-shaped ellipsoid with
shape features (nose, sockets, brow ridge, cheeks, lips, chin, ears). The
mouth and the eyes are slits along grid rows whose vertices are doubled, so
lips and lids can part. Eyeballs, brows, teeth, tongue, mouth cavity and a
neck are separate parts. Morph targets are named the ARKit way (jawOpen,
mouthStretch_L/R, eyeSquint_L/R, cheekSquint_L/R, browDown_L/R, eyeBlink_L/R)
and computed as differences between posed and rest surfaces, so the
default ARKit mapping drives this head like any ARKit head.

Coordinates: metres, y up, the face looks along +z; "left" is the
character's left (+x).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from exertion.viewer.head import Head, Part

TARGETS = ("jawOpen", "mouthStretch_L", "mouthStretch_R", "eyeSquint_L", "eyeSquint_R",
           "cheekSquint_L", "cheekSquint_R", "browDown_L", "browDown_R", "eyeBlink_L",
           "eyeBlink_R")


@dataclass(frozen=True)
class Identity:
    """What makes one procedural face look like a different person."""

    skin: tuple = (0.86, 0.68, 0.58)
    hair: tuple = (0.23, 0.16, 0.11)
    iris: tuple = (0.25, 0.42, 0.55)
    lips: tuple = (0.72, 0.38, 0.38)
    jaw_width: float = 1.0
    face_length: float = 1.0
    brow_height: float = 1.0
    eye_size: float = 1.0
    nose: float = 1.0
    hair_line: float = 0.78   # latitude (rad) where hair starts at the front
    shirt: tuple = (0.22, 0.30, 0.45)


# slit rows and extents (rad)
TH_MOUTH = -0.45
PH_MOUTH = 0.30
TH_EYE = 0.10
PH_EYE_C = 0.37
PH_EYE_W = 0.19
A, B, C = 0.075, 0.106, 0.095   # ellipsoid semi-axes x, y, z


def _g(d, s):
    return np.exp(-(d / s) ** 2)


def _lip_lens(phi):
    """Lip thickness across the mouth: full at the middle, none at the corners."""
    return np.sqrt(np.clip(1 - (phi / (PH_MOUTH * 1.06)) ** 2, 0, 1))


def smoothstep(e0, e1, x):
    t = np.clip((x - e0) / (e1 - e0), 0.0, 1.0)
    return t * t * (3 - 2 * t)


class _Builder:
    def __init__(self, ident: Identity, n_lon: int = 132, n_lat: int = 100):
        self.id = ident
        u = np.linspace(-1, 1, n_lon, endpoint=False)
        lon = np.pi * (0.55 * u + 0.45 * u ** 3)
        for target in (-PH_MOUTH, PH_MOUTH, -PH_EYE_C - PH_EYE_W, -PH_EYE_C + PH_EYE_W,
                       PH_EYE_C - PH_EYE_W, PH_EYE_C + PH_EYE_W):
            lon[np.argmin(np.abs(lon - target))] = target
        self.lon = np.sort(lon)
        v = np.linspace(-1, 1, n_lat)
        lat = (np.pi / 2 - 0.05) * (0.6 * v + 0.4 * v ** 3) + 0.05 * (1 - v ** 2) * -2
        lat = np.clip(lat, -np.pi / 2 + 0.02, np.pi / 2 - 0.02)
        for target in (TH_MOUTH, TH_EYE):
            lat[np.argmin(np.abs(lat - target))] = target
        self.lat = np.sort(lat)
        self._grid()

    # -- topology: grid + doubled slit vertices ---------------------------
    def _grid(self):
        nl, nt = len(self.lon), len(self.lat)
        P, T = np.meshgrid(self.lon, self.lat)          # (nt, nl)
        self.phi = P.ravel().copy()
        self.theta = T.ravel().copy()
        idx = np.arange(nt * nl).reshape(nt, nl)
        jm = int(np.argmin(np.abs(self.lat - TH_MOUTH)))
        je = int(np.argmin(np.abs(self.lat - TH_EYE)))
        self.side = np.zeros(nt * nl, np.int8)          # -1: lower edge of a slit
        dup = {}
        def slit(row, lo, hi):
            for i in range(nl):
                if lo < self.lon[i] < hi:
                    dup[(row, i)] = len(self.phi) + len(dup)
        slit(jm, -PH_MOUTH, PH_MOUTH)
        slit(je, -PH_EYE_C - PH_EYE_W, -PH_EYE_C + PH_EYE_W)
        slit(je, PH_EYE_C - PH_EYE_W, PH_EYE_C + PH_EYE_W)
        keys = sorted(dup, key=dup.get)
        self.phi = np.concatenate([self.phi, [self.lon[i] for _, i in keys]])
        self.theta = np.concatenate([self.theta, [self.lat[r] for r, _ in keys]])
        self.side = np.concatenate([self.side, -np.ones(len(keys), np.int8)])
        self.slit_row = np.zeros(len(self.phi), bool)
        self.slit_row[[idx[r, i] for r, i in keys]] = True
        self.slit_row[len(idx.ravel()):] = True
        faces = []
        for r in range(nt - 1):
            for i in range(nl):
                j = (i + 1) % nl
                a, b = idx[r, i], idx[r, j]          # lower row
                c, d = idx[r + 1, j], idx[r + 1, i]  # upper row
                # the lower row of this band is a slit's upper edge: keep originals;
                # the upper row is a slit's lower edge: use the doubled vertices
                c = dup.get((r + 1, j), c)
                d = dup.get((r + 1, i), d)
                faces.append((a, b, c))
                faces.append((a, c, d))
        # poles
        self.phi = np.concatenate([self.phi, [0.0, 0.0]])
        self.theta = np.concatenate([self.theta, [-np.pi / 2, np.pi / 2]])
        self.side = np.concatenate([self.side, [0, 0]])
        self.slit_row = np.concatenate([self.slit_row, [False, False]])
        south, north = len(self.phi) - 2, len(self.phi) - 1
        for i in range(nl):
            j = (i + 1) % nl
            faces.append((south, idx[0, j], idx[0, i]))
            faces.append((north, idx[nt - 1, i], idx[nt - 1, j]))
        self.faces = np.asarray(faces, dtype=np.uint32)

    # -- shape --------------------------------------------------------------
    def surface(self, phi, theta, radial_extra=0.0):
        ident = self.id
        jaw = 1 - 0.2 * ident.jaw_width ** -1 * smoothstep(-0.15, -1.25, theta)
        kx = jaw * (1 + 0.04 * smoothstep(-0.1, 0.7, theta) - 0.06 * smoothstep(0.9, 1.5, theta))
        kz = 1 - 0.12 * smoothstep(-0.3, -1.3, theta)
        cth = np.cos(theta)
        x = A * kx * cth * np.sin(phi)
        y = B * ident.face_length * np.sin(theta)
        z = C * kz * cth * np.cos(phi)
        P = np.stack([x, y, z], axis=-1)
        front = np.cos(phi).clip(0, 1)
        d = np.zeros_like(phi)
        nose = ident.nose
        d += nose * 0.024 * _g(phi, 0.09 + 0.1 * smoothstep(0.1, -0.3, theta)) * _g(theta + 0.18, 0.16)
        d += nose * 0.010 * _g(phi, 0.07) * _g(theta - 0.02, 0.18)                  # bridge
        d += nose * 0.008 * _g(np.abs(phi) - 0.12, 0.06) * _g(theta + 0.27, 0.05)   # alae
        eye_th = TH_EYE + 0.0
        for s in (-1, 1):
            d -= 0.010 * _g(phi - s * PH_EYE_C, 0.2) * _g(theta - eye_th, 0.12)     # socket
            d += 0.007 * ident.brow_height * _g(phi - s * PH_EYE_C, 0.28) * _g(
                theta - 0.27 * ident.brow_height, 0.06)                           # brow ridge
            d += 0.010 * _g(phi - s * 0.52, 0.2) * _g(theta + 0.13, 0.14)         # cheek
            d += 0.014 * _g(phi - s * 1.5, 0.09) * _g(theta - 0.02, 0.16)         # ear
        lens = _lip_lens(phi)
        d += 0.0065 * lens * _g(theta - (TH_MOUTH + 0.026 * lens), 0.028) * front  # upper lip
        d += 0.0075 * lens * _g(theta - (TH_MOUTH - 0.032 * lens), 0.034) * front  # lower lip
        d -= 0.004 * _g(phi, 0.3) * _g(theta - (TH_MOUTH - 0.13), 0.04)          # mentolabial
        d += 0.012 * _g(phi, 0.25) * _g(theta + 0.74, 0.12)                      # chin
        d -= 0.004 * _g(np.abs(phi) - PH_MOUTH - 0.03, 0.05) * _g(theta - TH_MOUTH, 0.05)
        d += radial_extra
        r = np.linalg.norm(P, axis=-1, keepdims=True)
        return P * (1 + d[..., None] / r)

    def offsets(self, state: dict):
        """Parameter-space moves (dphi, dtheta, radial) for a pose."""
        phi, th, lower = self.phi, self.theta, self.side < 0
        dphi = np.zeros_like(phi)
        dth = np.zeros_like(phi)
        rad = np.zeros_like(phi)
        eye = self.id.eye_size
        for s, name in ((1, "L"), (-1, "R")):
            squint = state.get("squint_" + name, 0.0)
            blink = state.get("blink_" + name, 0.0)
            cheek = state.get("cheek_" + name, 0.0)
            brow = state.get("brow_" + name, 0.0)
            stretch = state.get("stretch_" + name, 0.0)
            # eye opening (lens shaped): upper lid up, lower lid down
            u = (phi - s * PH_EYE_C) / (PH_EYE_W * eye)
            lens = np.sqrt(np.clip(1 - u ** 2, 0, 1))
            near = _g(phi - s * PH_EYE_C, PH_EYE_W * 1.3)
            above = (th > TH_EYE) | ((th == TH_EYE) & ~lower)
            up_open = 0.062 * eye * (1 - 0.55 * squint - 0.98 * blink + 0.25 * brow * 0)
            low_open = 0.030 * eye * (1 - 0.9 * squint - 0.6 * blink)
            fall_up = _g(th - TH_EYE, 0.09)
            fall_lo = _g(th - TH_EYE, 0.07)
            dth += np.where(above, up_open * lens * fall_up, -low_open * lens * fall_lo)
            # squint: cheeks rise and bulge, skin bunches under the eye
            c = squint * 0.6 + cheek
            dth += c * 0.035 * _g(phi - s * 0.45, 0.25) * _g(th + 0.08, 0.14)
            rad += c * 0.005 * _g(phi - s * 0.45, 0.22) * _g(th + 0.05, 0.12)
            rad -= squint * 0.0025 * _g(phi - s * (PH_EYE_C + PH_EYE_W + 0.05), 0.05) * _g(
                th - TH_EYE, 0.05)  # crow's feet
            # brows down (and in): the brow region and upper lid follow
            bw = brow * _g(phi - s * (PH_EYE_C - 0.02), 0.3) * _g(th - 0.3, 0.14)
            dth -= 0.07 * bw
            dphi -= s * 0.06 * bw
            rad += brow * 0.004 * _g(phi - s * 0.12, 0.08) * _g(th - 0.22, 0.06)  # glabella
            dth -= brow * 0.02 * near * above * lens * fall_up
            # mouth corner pulled out, down and back
            corner = _g(phi - s * PH_MOUTH, 0.22) * _g(th - TH_MOUTH, 0.14)
            dphi += s * 0.09 * stretch * corner
            dth -= 0.022 * stretch * corner
            rad -= 0.004 * stretch * corner
            lip = _g(phi - s * PH_MOUTH * 0.5, 0.22) * _g(th - TH_MOUTH, 0.05)
            dth += stretch * np.where(lower, -0.018, 0.004) * lip
        del near
        return dphi, dth, rad

    def jaw_weight(self):
        phi, th, lower = self.phi, self.theta, self.side < 0
        a = np.abs(phi)
        mask = 1 - smoothstep(0.95, 1.55, a)
        mask *= 1 - smoothstep(-1.38, -1.54, th)
        below = (th < TH_MOUTH) | ((th == TH_MOUTH) & lower)
        inside = a < PH_MOUTH
        c = np.where(inside, 0.5 * smoothstep(0.55 * PH_MOUTH, PH_MOUTH, a),
                     0.5 * (1 - smoothstep(PH_MOUTH, PH_MOUTH + 0.4, a)))
        c = np.where((th == TH_MOUTH) & (a == PH_MOUTH), 0.5, c)
        above_w = c * _g(th - TH_MOUTH, 0.09)
        side_w = smoothstep(TH_MOUTH + 0.25, TH_MOUTH - 0.05, th) * (1 - smoothstep(0.3, 0.9, a)) * 0
        return np.where(below, 1.0, above_w + side_w) * mask

    def jaw(self, P, amount, weights=None):
        """Rotate points about the jaw hinge (x axis behind the mouth)."""
        w = np.ones(len(P)) if weights is None else weights
        pivot = self.jaw_pivot
        ang = 0.36 * amount * w
        y, z = P[:, 1] - pivot[1], P[:, 2] - pivot[2]
        ca, sa = np.cos(ang), np.sin(ang)
        out = P.copy()
        out[:, 1] = pivot[1] + ca * y - sa * z
        out[:, 2] = pivot[2] + sa * y + ca * z
        return out

    @property
    def jaw_pivot(self):
        return np.array([0.0, B * self.id.face_length * np.sin(TH_MOUTH) + 0.035, -0.005])

    def skin(self, state: dict):
        dphi, dth, rad = self.offsets(state)
        P = self.surface(self.phi + dphi, self.theta + dth, rad)
        j = state.get("jaw", 0.0)
        if j:
            P = self.jaw(P, j, self.jaw_weight())
        return P


def _sphere(radius, n_lon=28, n_lat=18):
    lon = np.linspace(0, 2 * np.pi, n_lon, endpoint=False)
    lat = np.linspace(-np.pi / 2, np.pi / 2, n_lat)
    L, T = np.meshgrid(lon, lat)
    v = np.stack([np.cos(T) * np.sin(L), np.sin(T), np.cos(T) * np.cos(L)], -1).reshape(-1, 3)
    faces = []
    for r in range(n_lat - 1):
        for i in range(n_lon):
            j = (i + 1) % n_lon
            a, b, c, d = r * n_lon + i, r * n_lon + j, (r + 1) * n_lon + j, (r + 1) * n_lon + i
            faces += [(a, b, c), (a, c, d)]
    return v * radius, np.asarray(faces, np.uint32)


def _ribbon(points_a, points_b):
    """Quads between two polylines of equal length."""
    n = len(points_a)
    v = np.concatenate([points_a, points_b])
    f = []
    for i in range(n - 1):
        f += [(i, i + 1, n + i + 1), (i, n + i + 1, n + i)]
    return v, np.asarray(f, np.uint32)


def _colour(n, rgb):
    c = np.ones((n, 4), np.float32)
    c[:, :3] = rgb
    return c


def build_head(ident: Identity | None = None, name: str = "default head") -> Head:
    ident = ident or Identity()
    b = _Builder(ident)
    rest = b.skin({})
    poses = {
        "jawOpen": {"jaw": 1.0},
        "mouthStretch_L": {"stretch_L": 1.0}, "mouthStretch_R": {"stretch_R": 1.0},
        "eyeSquint_L": {"squint_L": 1.0}, "eyeSquint_R": {"squint_R": 1.0},
        "cheekSquint_L": {"cheek_L": 1.0}, "cheekSquint_R": {"cheek_R": 1.0},
        "browDown_L": {"brow_L": 1.0}, "browDown_R": {"brow_R": 1.0},
        "eyeBlink_L": {"blink_L": 1.0}, "eyeBlink_R": {"blink_R": 1.0},
    }
    skin_targets = {k: b.skin(s) - rest for k, s in poses.items()}

    # skin colours: skin, lips, hair
    col = _colour(len(rest), ident.skin)
    th, ph = b.theta, b.phi
    lens = _lip_lens(ph)
    top = TH_MOUTH + 0.058 * lens
    bottom = TH_MOUTH - 0.072 * lens
    lip = (smoothstep(top + 0.012, top - 0.004, th) * smoothstep(bottom - 0.012, bottom + 0.004, th)
           * np.clip(lens * 3, 0, 1))
    col[:, :3] = col[:, :3] * (1 - lip[:, None]) + np.asarray(ident.lips) * lip[:, None]
    hair_line = ident.hair_line - 0.35 * smoothstep(0.2, 1.6, np.abs(ph)) ** 1.5
    hair = smoothstep(hair_line - 0.03, hair_line + 0.03, th)
    hair = np.maximum(hair, smoothstep(1.9, 2.3, np.abs(ph)) * smoothstep(-0.5, -0.2, th))
    col[:, :3] = col[:, :3] * (1 - hair[:, None]) + np.asarray(ident.hair) * hair[:, None]
    # cheeks a little warmer
    blush = 0.25 * (_g(ph - 0.5, 0.2) + _g(ph + 0.5, 0.2)) * _g(th + 0.15, 0.12)
    col[:, 0] += blush * 0.08
    col[:, 1:3] -= blush[:, None] * 0.04
    parts = [Part("skin", rest, b.faces, col, targets=skin_targets)]

    # eyeballs with iris and pupil, behind the slits
    eye_r = 0.0125 * ident.eye_size
    ev, ef = _sphere(eye_r, 32, 20)
    for s, side in ((1, "L"), (-1, "R")):
        centre = b.surface(np.array([s * PH_EYE_C]), np.array([TH_EYE + 0.01]))[0]
        centre = centre - np.array([0, 0, eye_r * 0.78])
        d = ev / eye_r
        gaze = np.array([-0.08 * s, 0.0, 1.0])
        gaze /= np.linalg.norm(gaze)
        cosang = d @ gaze
        c = _colour(len(ev), (0.94, 0.93, 0.9))
        iris = cosang > 0.86
        c[iris, :3] = ident.iris
        c[cosang > 0.965, :3] = (0.03, 0.03, 0.03)
        parts.append(Part(f"eye_{side}", ev + centre, ef, c, roughness=0.25))

    # brows: ribbons above the eyes, following the brow region's moves
    for s, side in ((1, "L"), (-1, "R")):
        t = np.linspace(0, 1, 24)
        ph_b = s * (PH_EYE_C - 0.21 + 0.45 * t)
        th_b = 0.26 * ident.brow_height + 0.045 * np.sin(np.pi * (t * 0.85 + 0.1))
        width = 0.028 * (1 - 0.55 * t ** 2)
        def strip(state):
            saved = (b.phi, b.theta, b.side)
            pts = []
            for off in (-width / 2, width / 2):
                b.phi, b.theta = ph_b, th_b + off
                b.side = np.zeros(len(ph_b), np.int8)
                dphi, dth, rad = b.offsets(state)
                pts.append(b.surface(b.phi + dphi, b.theta + dth, rad + 0.0025))
            b.phi, b.theta, b.side = saved
            return _ribbon(*pts)
        bv, bf = strip({})
        targets = {k: strip(poses[k])[0] - bv for k in ("browDown_L", "browDown_R")}
        parts.append(Part(f"brow_{side}", bv, bf, _colour(len(bv), np.asarray(ident.hair) * 0.8),
                          roughness=0.9, double_sided=True, targets=targets))

    # mouth cavity (seen from inside), teeth and tongue
    mouth_c = b.surface(np.array([0.0]), np.array([TH_MOUTH]))[0] - np.array([0, 0.004, 0.03])
    cv, cf = _sphere(1.0, 24, 16)
    cv = cv * np.array([0.026, 0.017, 0.028]) + mouth_c - np.array([0, 0, 0.004])
    parts.append(Part("mouth", cv, cf[:, ::-1], _colour(len(cv), (0.16, 0.04, 0.05)),
                      roughness=0.9))
    ang = np.linspace(-0.85, 0.85, 20)
    def arc(radius, y0, y1, z0):
        a = np.stack([radius * np.sin(ang), np.full_like(ang, y0), z0 + radius * np.cos(ang)], -1)
        bb = np.stack([radius * np.sin(ang), np.full_like(ang, y1), z0 + radius * np.cos(ang)], -1)
        return _ribbon(a, bb)
    lip_y = mouth_c[1] + 0.004
    tz = mouth_c[2] - 0.004
    uv, uf = arc(0.019, lip_y + 0.0005, lip_y + 0.007, tz)
    parts.append(Part("teeth_upper", uv, uf, _colour(len(uv), (0.95, 0.93, 0.86)),
                      roughness=0.3, double_sided=True))
    lv, lf = arc(0.0175, lip_y - 0.0055, lip_y - 0.0015, tz - 0.002)
    parts.append(Part("teeth_lower", lv, lf, _colour(len(lv), (0.93, 0.91, 0.84)),
                      roughness=0.3, double_sided=True,
                      targets={"jawOpen": b.jaw(lv, 1.0) - lv}))
    gv, gf = _sphere(1.0, 20, 12)
    gv = gv * np.array([0.015, 0.005, 0.018]) + mouth_c + np.array([0, -0.005, -0.008])
    parts.append(Part("tongue", gv, gf, _colour(len(gv), (0.75, 0.36, 0.38)),
                      targets={"jawOpen": b.jaw(gv, 1.0) - gv}))

    # neck
    n_a, n_h = 40, 8
    a = np.linspace(0, 2 * np.pi, n_a, endpoint=False)
    ys = np.linspace(-0.045, -0.21, n_h)
    ring = np.stack([0.056 * np.sin(a), np.zeros_like(a), 0.052 * np.cos(a) - 0.018], -1)
    nv = np.concatenate([ring + np.array([0, y, 0]) for y in ys])
    nf = []
    for r in range(n_h - 1):
        for i in range(n_a):
            j = (i + 1) % n_a
            p, q = r * n_a + i, r * n_a + j
            nf += [(p, p + n_a, q), (q, p + n_a, q + n_a)]
    parts.append(Part("neck", nv, np.asarray(nf, np.uint32), _colour(len(nv), ident.skin)))

    # shoulders and chest in a shirt: a flattened half-ellipsoid
    sv, sf = _sphere(1.0, 40, 16)
    keep = sv[:, 1] > -0.2
    sv = sv * np.array([0.21, 0.10, 0.11]) + np.array([0.0, -0.25, -0.03])
    sv[:, 1] = np.where(keep, sv[:, 1], -0.25 - 0.10 * 0.2)
    parts.append(Part("torso", sv, sf, _colour(len(sv), ident.shirt), roughness=0.95))
    return Head(parts, name=name, source="built-in")

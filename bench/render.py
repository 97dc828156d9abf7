"""Avatar rendering speed: ms per frame at 512x512, pose changing every frame.

Goal (issue 3): default head <= 33 ms a frame here (the built-in MakeHuman
head; the procedural sample face beside it); the ICT head reported,
and the textured Rocketbox avatar beside the same head without its normal
map and without any texture (issue 19: what texturing and bumps cost).
Baselines in the same run: morph targets deformed in numpy with the vertex
buffer uploaded per pose (the renderer before issue 18), and pyrender's
stock configuration (its PBR shader and 4x multisampling). The light mesh
(drawn while faders move, issue 18) is measured beside the full one.

    python bench/render.py
"""

import time
from pathlib import Path

import numpy as np

from exertion.viewer.load import default_head
from exertion.viewer.procedural import build_head
from exertion.viewer.render import HeadRenderer

HEADS = Path(__file__).resolve().parents[2] / "shared" / "data" / "head"
ICT = HEADS / "ict-face-arkit.glb"
ROCKETBOX = HEADS / "rocketbox-style-asian-f1.glb"      # textured, 7 parts, 96 targets


def frames(n=60):
    rng = np.random.default_rng(0)
    for _ in range(n):
        yield dict(zip(("mouth_stretch", "mouth_open", "eye_squint", "brows"), rng.uniform(0, 1, 4)))


def measure(head, detail="full", **kw):
    with HeadRenderer(head, 512, 512, **kw) as r:
        r.set_detail(detail)
        for values in list(frames(5)):          # shaders compiled, caches warm
            r.render(values)
        times = []
        for values in frames():
            t = time.perf_counter()
            r.render(values)
            times.append(time.perf_counter() - t)
    return np.median(times) * 1000, np.percentile(times, 95) * 1000


def main():
    heads = [("default head", default_head()), ("procedural", build_head())]
    if ICT.exists():
        from exertion.viewer.gltf import load_gltf

        heads.append(("ICT head", load_gltf(ICT)))
    else:
        print(f"(ICT head not found at {ICT}: skipped)")
    if ROCKETBOX.exists():
        import copy

        from exertion.viewer.gltf import load_gltf

        textured = load_gltf(ROCKETBOX)

        def without(**fields):                  # the same head with less: baselines
            h = copy.copy(textured)
            h.parts = [copy.copy(p) for p in textured.parts]
            for p in h.parts:
                for k, v in fields.items():
                    setattr(p, k, v)
            return h

        heads += [("Rocketbox", textured), ("Rocketbox no bumps", without(normal_texture=None)),
                  ("Rocketbox plain", without(texture=None, normal_texture=None, uv=None))]
    print("ms per frame at 512x512, a new pose every frame (median / p95)")
    for name, head in heads:
        ours = measure(head)
        light = measure(head, "light")
        numpy_ = measure(head, gpu_morph=False)
        stock = measure(head, samples=4, stock_shader=True)
        goal = ""
        if name == "default head":
            goal = "   goal <= 33 ms: " + ("met" if ours[0] <= 33 else "MISSED")
        print(f"  {name:18s} {head.vertex_count:6d} vertices: GPU morph {ours[0]:5.1f} / "
              f"{ours[1]:5.1f} ms, light mesh {light[0]:5.1f} / {light[1]:5.1f} ms | numpy "
              f"morph {numpy_[0]:5.1f} / {numpy_[1]:5.1f} ms ({numpy_[0] / ours[0]:.2f}x, light "
              f"{numpy_[0] / light[0]:.2f}x) | pyrender stock {stock[0]:5.1f} / {stock[1]:5.1f}"
              f" ms ({stock[0] / ours[0]:.2f}x){goal}")


if __name__ == "__main__":
    main()

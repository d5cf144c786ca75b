#!/usr/bin/env python3
"""Independent reference numbers for the body model (standard library only).

Reads the raw MakeHuman files of the shared data directly (base.obj, the macro *.target.gz,
rig.default.json), blends the macro targets with MakeHuman 1.1's rule and prints, as JSON,
a few skin-vertex positions and joint heads/tails for a few macro settings, in metres in the
model frame (MakeHuman axes: +x subject's left, +y superior, +z anterior).  It also records the
rig's `default_position` values (Blender frame) converted to the model frame.

Usage: python3 edge/tests/body_reference.py [SHARED_DIR] > edge/tests/data/body_reference.json
"""
import gzip
import json
import os
import sys

SHARED = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), "../../../shared")
MH = os.path.join(SHARED, "data/anatomy/makehuman")

VERTICES = [0, 1000, 4223, 6500, 8451, 10712, 13379]
BONES = ["root", "spine05", "spine01", "neck01", "upperarm01.L", "lowerarm01.R", "upperleg01.L",
         "lowerleg01.R", "foot.L", "breast.R", "head"]
CASES = [
    dict(gender=0.5, age=0.5, muscle=0.5, weight=0.5, height=0.5, proportions=0.5),
    dict(gender=1.0, age=0.5, muscle=0.5, weight=0.5, height=0.5, proportions=0.5),
    dict(gender=0.0, age=0.8, muscle=0.3, weight=0.9, height=0.2, proportions=0.7),
    dict(gender=0.7, age=1.0, muscle=1.0, weight=0.1, height=0.95, proportions=0.0),
]


def read_obj():
    verts, groups, cur = [], {}, None
    with open(os.path.join(MH, "3dobjs/base.obj")) as f:
        for line in f:
            p = line.split()
            if not p:
                continue
            if p[0] == "v":
                verts.append([float(c) for c in p[1:4]])
            elif p[0] == "g":
                cur = p[1]
                groups.setdefault(cur, set())
            elif p[0] == "f":
                for t in p[1:]:
                    groups[cur].add(int(t.split("/")[0]) - 1)
    return verts, groups


def hat3(v):
    mx, mn = max(0.0, 2 * v - 1), max(0.0, 1 - 2 * v)
    return {"min": mn, "average": 1 - mx - mn, "max": mx}


def coefficients(m):
    """MakeHuman 1.1 macro weights -> {target path: coefficient}."""
    g = {"female": 1 - m["gender"], "male": m["gender"]}
    old = 2 * m["age"] - 1
    a = {"young": 1 - old, "old": old}
    mu, we = hat3(m["muscle"]), hat3(m["weight"])
    h = {"minheight": max(0.0, 1 - 2 * m["height"]), "maxheight": max(0.0, 2 * m["height"] - 1)}
    pr = {"idealproportions": max(0.0, 2 * m["proportions"] - 1),
          "uncommonproportions": max(0.0, 1 - 2 * m["proportions"])}
    out = {}
    for gk, gv in g.items():
        for ak, av in a.items():
            for r in ("african", "asian", "caucasian"):
                out[f"macrodetails/{r}-{gk}-{ak}"] = gv * av / 3
            for mk, mv in mu.items():
                for wk, wv in we.items():
                    base = gv * av * mv * wv
                    out[f"macrodetails/universal-{gk}-{ak}-{mk}muscle-{wk}weight"] = base
                    for hk, hv in h.items():
                        out[f"macrodetails/height/{gk}-{ak}-{mk}muscle-{wk}weight-{hk}"] = base * hv
                    for pk, pv in pr.items():
                        out[f"macrodetails/proportions/{gk}-{ak}-{mk}muscle-{wk}weight-{pk}"] = base * pv
    return {k: v for k, v in out.items() if abs(v) >= 1e-9}


def blend(base, coeffs):
    v = [list(p) for p in base]
    for path, c in sorted(coeffs.items()):
        with gzip.open(os.path.join(MH, "targets", path + ".target.gz"), "rt") as f:
            for line in f:
                p = line.split()
                if p:
                    i = int(p[0])
                    for k in range(3):
                        v[i][k] += c * float(p[k + 1])
    return [[0.1 * c for c in p] for p in v]  # decimetres -> metres


def anchor(spec, groups):
    s = spec["strategy"]
    if s == "CUBE":
        return sorted(groups[spec["cube_name"]])
    if s == "VERTEX":
        return [spec["vertex_index"]]
    return list(spec["vertex_indices"])


def mean(v, idx):
    return [sum(v[i][k] for i in idx) / len(idx) for k in range(3)]


def main():
    base, groups = read_obj()
    with open(os.path.join(MH, "rigs/standard/rig.default.json")) as f:
        rig = json.load(f)
    cases = []
    for m in CASES:
        v = blend(base, coefficients(m))
        body = range(13380)
        ys = [v[i][1] for i in body]
        cases.append({
            "macros": m,
            "stature_m": max(ys) - min(ys),
            "vertices": {str(i): v[i] for i in VERTICES},
            "heads": {b: mean(v, anchor(rig[b]["head"], groups)) for b in BONES},
            "tails": {b: mean(v, anchor(rig[b]["tail"], groups)) for b in BONES},
        })
    # Blender (x, y, z) = model (x, -z, y)  =>  model = (x, z, -y).
    default_heads = {b: [d["head"]["default_position"][0], d["head"]["default_position"][2],
                         -d["head"]["default_position"][1]] for b, d in sorted(rig.items())}
    json.dump({"source": "edge/tests/body_reference.py", "cases": cases,
               "default_heads": default_heads}, sys.stdout, indent=1, sort_keys=True)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""An external detector for graspsim, in Python with numpy only: antipodal grasps from the depth
image. The protocol (docs/external-detectors.md): one JSON request per line on stdin, one JSON
answer per line on stdout, until stdin closes.

    graspsim run scenes/default.toml --detector "external:python3 examples/detectors/depth_antipodal.py"

The object is whatever stands more than 4 mm above the table; the grasp closes across its short
axis through its centre, opened 12 px wider than it is there; further grasps turn 20° each way.
"""
import json
import struct
import sys
import zlib

import numpy as np


def read_png(path):
    """A non-interlaced 8/16-bit grey or RGB(A) PNG as a numpy array (rows, columns[, channels])."""
    with open(path, "rb") as f:
        data = f.read()
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        raise ValueError(f"{path}: not a PNG")
    pos, idat, header = 8, [], None
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos:pos + 4])
        kind = data[pos + 4:pos + 8]
        body = data[pos + 8:pos + 8 + length]
        if kind == b"IHDR":
            header = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat.append(body)
        pos += 12 + length
    width, height, depth, colour, _, _, interlace = header
    channels = {0: 1, 2: 3, 4: 2, 6: 4}[colour]
    if interlace or depth not in (8, 16):
        raise ValueError(f"{path}: only non-interlaced 8- or 16-bit PNGs are read")
    bpp = channels * depth // 8
    stride = width * bpp
    raw = zlib.decompress(b"".join(idat))
    out = np.zeros((height, stride), dtype=np.uint8)
    prev = np.zeros(stride, dtype=np.int32)
    for y in range(height):
        kind = raw[y * (stride + 1)]
        line = np.frombuffer(raw, dtype=np.uint8, count=stride, offset=y * (stride + 1) + 1).astype(np.int32)
        cur = np.zeros(stride, dtype=np.int32)
        if kind == 0:
            cur = line
        elif kind == 2:
            cur = (line + prev) & 0xFF
        else:
            # Sub, Average and Paeth depend on the reconstructed bytes to the left: byte by byte.
            for i in range(stride):
                a = cur[i - bpp] if i >= bpp else 0
                b = prev[i]
                c = prev[i - bpp] if i >= bpp else 0
                if kind == 1:
                    p = a
                elif kind == 3:
                    p = (a + b) // 2
                else:
                    pa, pb, pc = abs(b - c), abs(a - c), abs(a + b - 2 * c)
                    p = a if pa <= pb and pa <= pc else (b if pb <= pc else c)
                cur[i] = (line[i] + p) & 0xFF
        out[y] = cur
        prev = cur
    if depth == 16:
        img = out.view(">u2").astype(np.float64)
    else:
        img = out.astype(np.float64)
    return img.reshape(height, width, channels)[:, :, 0] if channels == 1 else img.reshape(height, width, channels)


def detect(request):
    if not request.get("depth"):
        return []
    depth_m = read_png(request["depth"]) / 10_000.0  # 16-bit PNG in 0.1 mm units
    camera = request.get("camera")
    if camera:
        table = camera["height_m"]
    else:
        border = np.concatenate([depth_m[:4].ravel(), depth_m[-4:].ravel(), depth_m[:, :4].ravel(), depth_m[:, -4:].ravel()])
        border = border[border > 0]
        table = float(np.median(border)) if border.size else 1.0
    mask = (depth_m > 0) & (table - depth_m > 0.004)
    v, u = np.nonzero(mask)
    if u.size < 5:
        return []
    cu, cv = u.mean(), v.mean()
    cov = np.cov(np.stack([u - cu, v - cv]))
    values, vectors = np.linalg.eigh(cov)
    minor = vectors[:, 0]  # the short axis, in (u, v)
    grasps = []
    for turn in [0.0, 20.0, -20.0, 40.0, -40.0][: max(1, request.get("top_k", 1))]:
        # Image angles are anticlockwise with v pointing down.
        theta = np.degrees(np.arctan2(-minor[1], minor[0])) + turn
        t = np.radians(theta)
        d = np.array([np.cos(t), -np.sin(t)])
        n = np.array([np.sin(t), np.cos(t)])
        rel = np.stack([u - cu, v - cv], axis=1)
        band = np.abs(rel @ n) <= 10.0
        if not band.any():
            continue
        s = rel[band] @ d
        lo, hi = s.min() - 0.5, s.max() + 0.5
        mid = (lo + hi) / 2
        theta = (theta + 90.0) % 180.0 - 90.0
        grasps.append({
            "x": float(cu + mid * d[0]), "y": float(cv + mid * d[1]), "theta_deg": float(theta),
            "h": 20.0, "w": float(hi - lo + 12.0), "score": float(1.0 - abs(turn) / 90.0),
        })
    return grasps


def main():
    for line in sys.stdin:
        if not line.strip():
            continue
        request = json.loads(line)
        print(json.dumps({"grasps": detect(request)}), flush=True)


if __name__ == "__main__":
    main()

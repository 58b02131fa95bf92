#!/usr/bin/env python3
"""An example handme policy: a template for `handme bench --retriever "external:CMD"`.

Run it with

    handme bench --retriever "external:python3 examples/policy.py"

It speaks the JSON-lines policy protocol (docs/policy-protocol.md): it reads one request per
line on stdin, writes one reply per line on stdout (flushed at once), logs only to stderr
(stdout is reserved for replies), and exits cleanly when stdin closes.

Python 3 standard library only. The crops are decoded with zlib (8-bit greyscale, grey+alpha,
RGB or RGBA, non-interlaced; all five PNG filters).

The heuristic (deliberately naive, its quality does not matter):

    score = colourful_fraction - 0.1 * occluded_fraction

where colourful_fraction is the fraction of the crop's opaque pixels whose channel spread
max(r, g, b) - min(r, g, b) is at least COLOURFUL_SPREAD (48 of 255): it prefers vivid
objects over grey ones and the table, and slightly prefers the less hidden ones. The command
is ignored. A candidate whose crop cannot be read makes the whole reply an "error" reply.
"""

import json
import struct
import sys
import zlib

COLOURFUL_SPREAD = 48
OCCLUSION_PENALTY = 0.1
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
CHANNELS = {0: 1, 2: 3, 4: 2, 6: 4}  # PNG colour type -> channels (8-bit only)


def log(*args):
    print("policy.py:", *args, file=sys.stderr, flush=True)


def paeth(a, b, c):
    p = a + b - c
    pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
    if pa <= pb and pa <= pc:
        return a
    if pb <= pc:
        return b
    return c


def read_png(path):
    """Returns (width, height, channels, rows): rows is a list of bytearrays of samples."""
    with open(path, "rb") as f:
        data = f.read()
    if data[:8] != PNG_SIGNATURE:
        raise ValueError(f"{path}: not a PNG file")
    pos, idat, header = 8, [], None
    while pos + 8 <= len(data):
        (length,) = struct.unpack(">I", data[pos : pos + 4])
        kind = data[pos + 4 : pos + 8]
        body = data[pos + 8 : pos + 8 + length]
        pos += 12 + length  # length, type, body, CRC
        if kind == b"IHDR":
            header = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat.append(body)
        elif kind == b"IEND":
            break
    if header is None:
        raise ValueError(f"{path}: no IHDR chunk")
    width, height, depth, colour, _compression, _filter, interlace = header
    if depth != 8 or colour not in CHANNELS or interlace != 0:
        raise ValueError(
            f"{path}: bit depth {depth}, colour type {colour}, interlace {interlace}: "
            "expected 8-bit greyscale/RGB(A), not interlaced"
        )
    bpp = CHANNELS[colour]
    stride = width * bpp
    raw = zlib.decompress(b"".join(idat))
    if len(raw) != height * (stride + 1):
        raise ValueError(f"{path}: {len(raw)} bytes of image data, expected {height * (stride + 1)}")
    rows, prev = [], bytearray(stride)
    for y in range(height):
        start = y * (stride + 1)
        kind = raw[start]
        line = bytearray(raw[start + 1 : start + 1 + stride])
        if kind == 1:  # Sub
            for i in range(bpp, stride):
                line[i] = (line[i] + line[i - bpp]) & 0xFF
        elif kind == 2:  # Up
            for i in range(stride):
                line[i] = (line[i] + prev[i]) & 0xFF
        elif kind == 3:  # Average
            for i in range(stride):
                left = line[i - bpp] if i >= bpp else 0
                line[i] = (line[i] + ((left + prev[i]) >> 1)) & 0xFF
        elif kind == 4:  # Paeth
            for i in range(stride):
                left = line[i - bpp] if i >= bpp else 0
                up_left = prev[i - bpp] if i >= bpp else 0
                line[i] = (line[i] + paeth(left, prev[i], up_left)) & 0xFF
        elif kind != 0:
            raise ValueError(f"{path}: row {y} has unknown filter type {kind}")
        rows.append(line)
        prev = line
    return width, height, bpp, rows


def colourful_fraction(path):
    """The fraction of opaque pixels whose channel spread is at least COLOURFUL_SPREAD."""
    width, _height, bpp, rows = read_png(path)
    if bpp < 3:
        return 0.0  # greyscale: nothing is colourful
    opaque = colourful = 0
    for row in rows:
        for x in range(width):
            px = row[x * bpp : x * bpp + bpp]
            if bpp == 4 and px[3] == 0:
                continue
            opaque += 1
            if max(px[:3]) - min(px[:3]) >= COLOURFUL_SPREAD:
                colourful += 1
    return colourful / opaque if opaque else 0.0


def score(candidate):
    occluded = candidate.get("occluded_fraction") or 0.0
    return colourful_fraction(candidate["crop_png"]) - OCCLUSION_PENALTY * occluded


def answer(request):
    episode_id = request.get("episode_id")
    if request.get("protocol") != 1 or request.get("type") != "score":
        return {"episode_id": episode_id, "error": f"unsupported request {request.get('protocol')!r}/{request.get('type')!r}"}
    try:
        scores = [score(c) for c in request["candidates"]]
    except (OSError, ValueError, KeyError, zlib.error) as e:
        return {"episode_id": episode_id, "error": f"{type(e).__name__}: {e}"}
    return {"episode_id": episode_id, "scores": scores}


def main():
    log("ready")
    for line in sys.stdin:
        if not line.strip():
            continue
        reply = answer(json.loads(line))
        sys.stdout.write(json.dumps(reply) + "\n")
        sys.stdout.flush()
    log("stdin closed, exiting")


if __name__ == "__main__":
    main()

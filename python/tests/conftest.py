"""Shared helpers: the xtask binary (for comparisons with the command line), a tiny PNG
writer, and safetensors reading, all from the standard library and numpy."""

import json
import os
import struct
import subprocess
import zlib
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def xtask():
    """The `cargo xtask` binary built by `cargo test --workspace` (.ci/run sets
    IM2PATH_XTASK); without it the comparisons with the command line are skipped."""
    path = os.environ.get("IM2PATH_XTASK")
    if not path:
        pytest.skip("IM2PATH_XTASK is not set (.ci/run sets it to target/debug/xtask)")
    if not Path(path).is_file():
        pytest.fail(f"IM2PATH_XTASK={path} is not a file")

    def run(*args):
        done = subprocess.run([path, *args], cwd=REPO, capture_output=True, text=True)
        assert done.returncode == 0, f"xtask {' '.join(args)} failed:\n{done.stderr}"
        return done

    return run


def write_png_gray(path, pixels):
    """An 8-bit grayscale PNG of the uint8 array `pixels` (height, width)."""
    h, w = pixels.shape
    raw = b"".join(b"\x00" + pixels[y].tobytes() for y in range(h))

    def chunk(kind, data):
        body = kind + data
        return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body) & 0xFFFFFFFF)

    header = struct.pack(">IIBBBBB", w, h, 8, 0, 0, 0, 0)
    Path(path).write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))


DTYPES = {"U8": np.uint8, "I32": np.int32, "I64": np.int64, "F32": np.float32, "F64": np.float64}


def read_safetensors(path):
    """Name -> (dtype, shape, raw bytes) of a safetensors file."""
    data = Path(path).read_bytes()
    (n,) = struct.unpack("<Q", data[:8])
    header = json.loads(data[8 : 8 + n])
    header.pop("__metadata__", None)
    body = data[8 + n :]
    return {name: (DTYPES[t["dtype"]], tuple(t["shape"]), body[t["data_offsets"][0] : t["data_offsets"][1]]) for name, t in header.items()}


def read_png_gray(path):
    """An 8-bit gray, non-interlaced PNG as a (height, width) uint8 array: the inverse of
    write_png_gray, with the five row filters of the PNG specification (one byte per pixel)."""
    data = Path(path).read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path}: not a PNG"
    at, idat, size = 8, b"", None
    while at < len(data):
        (n,) = struct.unpack(">I", data[at : at + 4])
        kind, body = data[at + 4 : at + 8], data[at + 8 : at + 8 + n]
        if kind == b"IHDR":
            w, h, depth, colour, _, _, interlace = struct.unpack(">IIBBBBB", body)
            assert (depth, colour, interlace) == (8, 0, 0), f"{path}: not 8-bit gray, non-interlaced"
            size = (w, h)
        elif kind == b"IDAT":
            idat += body
        at += 12 + n
    w, h = size
    raw = zlib.decompress(idat)
    out = np.zeros((h, w), dtype=np.int32)
    prior = np.zeros(w, dtype=np.int32)
    for y in range(h):
        f = raw[y * (w + 1)]
        row = np.frombuffer(raw, dtype=np.uint8, count=w, offset=y * (w + 1) + 1).astype(np.int32)
        if f == 0:
            cur = row
        elif f == 2:
            cur = (row + prior) & 255
        else:
            cur = np.zeros(w, dtype=np.int32)
            for x in range(w):
                left = cur[x - 1] if x else 0
                up, corner = prior[x], (prior[x - 1] if x else 0)
                if f == 1:
                    pred = left
                elif f == 3:
                    pred = (left + up) // 2
                else:
                    p = left + up - corner
                    pa, pb, pc = abs(p - left), abs(p - up), abs(p - corner)
                    pred = left if pa <= pb and pa <= pc else (up if pb <= pc else corner)
                cur[x] = (row[x] + pred) & 255
        out[y], prior = cur, cur
    return out.astype(np.uint8)

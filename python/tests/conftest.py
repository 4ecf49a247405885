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

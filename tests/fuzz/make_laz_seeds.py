#!/usr/bin/env python3
"""Writes LAZ seeds: every LAS seed of a compressible layout (formats 0-3, 6-8) compressed
by our writer into corpus/las/ (for the file target), and for the chunk-codec target
(corpus/laz/) each one's first chunk in decode mode and its raw records in round-trip mode.
Needs a built `sscreg` (argument 1). Run once; the seeds are committed."""
import os, struct, subprocess, sys

here = os.path.dirname(os.path.abspath(__file__))
sscreg = sys.argv[1]
las_dir = os.path.join(here, "corpus", "las")
laz_dir = os.path.join(here, "corpus", "laz")
os.makedirs(laz_dir, exist_ok=True)
FORMATS = [0, 1, 2, 3, 6, 7, 8]
STD = [20, 28, 26, 34, 57, 63, 30, 36, 38, 59, 67]

for name in sorted(os.listdir(las_dir)):
    if not name.endswith(".las"):
        continue
    src = os.path.join(las_dir, name)
    b = open(src, "rb").read()
    if len(b) < 227 or b[:4] != b"LASF":
        continue
    fmt = b[104] & 0x3F
    if fmt not in FORMATS:
        continue
    out = os.path.join(las_dir, name[:-4] + ".laz")
    if subprocess.run([sscreg, "convert", src, out], capture_output=True).returncode != 0:
        continue
    z = open(out, "rb").read()
    off = struct.unpack_from("<I", z, 96)[0]
    rl = struct.unpack_from("<H", z, 105)[0]
    table = struct.unpack_from("<q", z, off)[0]
    extra = rl - STD[fmt]
    if extra > 3:
        continue
    sel = FORMATS.index(fmt) | (extra << 3)
    n = (table - off - 8) and max(1, min(4096, (len(b) - struct.unpack_from("<I", b, 96)[0]) // rl))
    chunk = z[off + 8:table]
    open(os.path.join(laz_dir, name[:-4] + ".chunk"), "wb").write(bytes([sel, (n - 1) & 0xFF, ((n - 1) >> 8) & 0x0F]) + chunk)
    recs = b[struct.unpack_from("<I", b, 96)[0]:][: n * rl]
    open(os.path.join(laz_dir, name[:-4] + ".records"), "wb").write(bytes([sel | 0x20]) + recs)

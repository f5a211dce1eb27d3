#!/usr/bin/env python3
"""Writes small LAS seed files (versions 1.0-1.4, point formats 0-10, VLRs, EVLRs, extra
bytes) into tests/fuzz/corpus/las for the fuzzer. Run once; the seeds are committed."""
import os, struct

STD = [20, 28, 26, 34, 57, 63, 30, 36, 38, 59, 67]
out = os.path.join(os.path.dirname(__file__), "corpus", "las")
os.makedirs(out, exist_ok=True)

def las(minor, fmt, n=4, extra=0, vlrs=(), evlrs=()):
    hsize = {0: 227, 1: 227, 2: 227, 3: 235, 4: 375}[minor]
    vlr_bytes = b"".join(struct.pack("<H16sHH32s", 0, u.encode(), r, len(d), b"seed") + d for u, r, d in vlrs)
    offset = hsize + len(vlr_bytes)
    rl = STD[fmt] + extra
    pts = b""
    for i in range(n):
        rec = bytearray(rl)
        struct.pack_into("<iiiH", rec, 0, 1000 * i, -500 * i, 7 * i, 100 + i)
        if fmt >= 6:
            rec[14] = 0x11; rec[16] = 2
            struct.pack_into("<d", rec, 22, 302400.0 + i)
        else:
            rec[14] = 0x09; rec[15] = 2
            if fmt != 0 and fmt != 2:
                struct.pack_into("<d", rec, 20, 302400.0 + i)
        pts += bytes(rec)
    ev = b"".join(struct.pack("<H16sHQ32s", 0, u.encode(), r, len(d), b"seed") + d for u, r, d in evlrs)
    h = bytearray(hsize)
    h[0:4] = b"LASF"
    h[24] = 1; h[25] = minor
    struct.pack_into("<H", h, 94, hsize)
    struct.pack_into("<I", h, 96, offset)
    struct.pack_into("<I", h, 100, len(vlrs))
    h[104] = fmt
    struct.pack_into("<H", h, 105, rl)
    struct.pack_into("<I", h, 107, n if fmt < 6 else 0)
    struct.pack_into("<ddd", h, 131, 0.001, 0.001, 0.001)
    struct.pack_into("<ddd", h, 155, 691000.0, 5334000.0, 0.0)
    struct.pack_into("<dddddd", h, 179, 691003.0, 691000.0, 5334000.0, 5333998.5, 0.021, 0.0)
    if minor == 4:
        struct.pack_into("<QIQ", h, 235, offset + len(pts) if evlrs else 0, len(evlrs), n)
    return bytes(h) + vlr_bytes + pts + ev

wkt = b'PROJCS["WGS 84 / UTM zone 32N"]\0'
for minor in range(5):
    for fmt in range(11):
        if fmt >= 6 and minor < 4:
            continue
        name = f"v1{minor}_pf{fmt}.las"
        with open(os.path.join(out, name), "wb") as f:
            f.write(las(minor, fmt))
with open(os.path.join(out, "v14_pf6_vlr_evlr_extra.las"), "wb") as f:
    f.write(las(4, 6, n=3, extra=4, vlrs=[("LASF_Projection", 2112, wkt)], evlrs=[("sscreg", 7, b"x" * 40)]))
with open(os.path.join(out, "v12_pf3_vlr.las"), "wb") as f:
    f.write(las(2, 3, n=2, vlrs=[("LASF_Projection", 34735, struct.pack("<8H", 1, 1, 0, 1, 3072, 0, 1, 32632))]))
with open(os.path.join(out, "laz_flag.las"), "wb") as f:
    b = bytearray(las(2, 3)); b[104] |= 0x80; f.write(bytes(b))

#!/usr/bin/env python3
"""Writes small (1/16 size) JPEG copies of photos with an embedded ICC colour profile (APP2
ICC_PROFILE markers, as phone cameras and photo software write them), for the OpenImageIO
thread-safety test (common/image/image_io_threads_test.cc, docs/THREADS.md).

    make_icc_jpegs.py OUT_DIR COPIES IMAGE.jpg [IMAGE.jpg ...]

writes COPIES files per image. Each profile is a valid ICC v2 display profile built here
(header, tag table, desc, cprt, wtpt, rXYZ/gXYZ/bXYZ with the sRGB primaries, gamma-2.2 TRCs)
plus private tags whose signatures differ from file to file. OpenImageIO 2.4 looks every tag
signature up in a static map with operator[], which inserts the names it does not know: two
threads inserting at once corrupt the map (upstream issue #3756). Real profiles carry such tags
(chad, lumi, meas, tech, view, vendor tags); distinct ones per file make every first open of a
file an insertion, so the race shows in a short test. No third party's profile is copied.
Standard library only; the images are resized with oiiotool (openimageio-tools) first.
"""
import os
import struct
import subprocess
import sys


def s15f16(v):
    return struct.pack(">i", int(round(v * 65536)))


def xyz_tag(x, y, z):
    return b"XYZ " + b"\0" * 4 + s15f16(x) + s15f16(y) + s15f16(z)


def desc_tag(text):
    ascii_ = text.encode("ascii") + b"\0"
    body = b"desc" + b"\0" * 4 + struct.pack(">I", len(ascii_)) + ascii_
    body += struct.pack(">II", 0, 0)  # Unicode language code and count
    body += struct.pack(">HB", 0, 0) + b"\0" * 67  # ScriptCode
    return body


def text_tag(text):
    return b"text" + b"\0" * 4 + text.encode("ascii") + b"\0"


def curv_tag(gamma):
    return b"curv" + b"\0" * 4 + struct.pack(">IH", 1, int(round(gamma * 256)))


def make_profile(unique=None, private_tags=0):
    tags = [
        (b"desc", desc_tag("vloc test sRGB-like profile")),
        (b"cprt", text_tag("No copyright, use freely")),
        (b"wtpt", xyz_tag(0.9505, 1.0, 1.0891)),
        (b"rXYZ", xyz_tag(0.4361, 0.2225, 0.0139)),
        (b"gXYZ", xyz_tag(0.3851, 0.7169, 0.0971)),
        (b"bXYZ", xyz_tag(0.1431, 0.0606, 0.7141)),
        (b"rTRC", curv_tag(2.2)),
        (b"gTRC", curv_tag(2.2)),
        (b"bTRC", curv_tag(2.2)),
    ]
    for k in range(private_tags):  # signatures unique to this file, e.g. "Vbac"
        sig = bytes([86 + unique % 4, 65 + (unique // 4) % 26, 97 + k % 26, 97 + (k // 26) % 26])
        tags.append((sig, xyz_tag(0.1, 0.2, 0.3)))
    table_size = 4 + 12 * len(tags)
    offset = 128 + table_size
    table = struct.pack(">I", len(tags))
    data = b""
    for sig, body in tags:
        while len(body) % 4:
            body += b"\0"
        table += sig + struct.pack(">II", offset + len(data), len(body))
        data += body
    size = 128 + len(table) + len(data)
    header = struct.pack(">I", size) + b"none" + bytes([2, 0x10, 0, 0])
    header += b"mntr" + b"RGB " + b"XYZ "
    header += struct.pack(">6H", 2026, 1, 1, 0, 0, 0)
    header += b"acsp" + b"APPL" + struct.pack(">I", 0) + b"none" + b"none"
    header += b"\0" * 8 + struct.pack(">I", 0)
    header += s15f16(0.9642) + s15f16(1.0) + s15f16(0.8249) + b"none"
    header += b"\0" * (128 - len(header))
    assert len(header) == 128
    return header + table + data


def embed(jpeg, profile):
    assert jpeg[:2] == b"\xff\xd8", "not a JPEG"
    payload = b"ICC_PROFILE\0" + bytes([1, 1]) + profile
    segment = b"\xff\xe2" + struct.pack(">H", len(payload) + 2) + payload
    return jpeg[:2] + segment + jpeg[2:]


def main():
    out_dir, copies, images = sys.argv[1], int(sys.argv[2]), sys.argv[3:]
    os.makedirs(out_dir, exist_ok=True)
    unique = 0
    for path in images:
        stem = os.path.splitext(os.path.basename(path))[0].lower()
        tmp = os.path.join(out_dir, "tmp-" + stem + ".jpg")
        subprocess.run(["oiiotool", "--nosoftwareattrib", path, "--resize", "6.25%",
                        "--compression", "jpeg:85", "-o", tmp], check=True)
        with open(tmp, "rb") as f:
            jpeg = f.read()
        os.remove(tmp)
        for c in range(copies):
            data = embed(jpeg, make_profile(unique, private_tags=60))
            unique += 1
            with open(os.path.join(out_dir, "%s-%d.jpg" % (stem, c)), "wb") as f:
                f.write(data)


if __name__ == "__main__":
    main()

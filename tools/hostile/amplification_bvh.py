#!/usr/bin/env python3
"""Writes an amplification file: a BVH whose non-root joints all say
CHANNELS 0, so each frame line is a few bytes while the reader's motion model
still keeps every joint of every frame (56 bytes each).

  tools/hostile/amplification_bvh.py --like TAKE.bvh --frames 1600000 --out big.bvh

--like copies the joint names and offsets of a real take (so that the file
resolves a rig and goes on to be encoded); the root keeps 6 channels and every
frame line is "0 0 0 0 0 0". See docs/limits.md.
"""
import argparse
import re
import sys


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--like", required=True, help="a BVH whose hierarchy to copy")
    ap.add_argument("--frames", type=int, default=1_600_000)
    ap.add_argument("--frame-time", default="0.008333")
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    text = open(args.like, encoding="utf-8").read()
    head = text[: text.index("MOTION")]
    out, first = [], True
    for line in head.splitlines():
        m = re.match(r"(\s*)CHANNELS\s+\d+", line)
        if m:
            line = m.group(1) + ("CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation"
                                 if first else "CHANNELS 0")
            first = False
        out.append(line)
    joints = sum(1 for l in out if re.match(r"\s*(ROOT|JOINT)\s", l))
    with open(args.out, "w", encoding="utf-8") as f:
        f.write("\n".join(out) + "\n")
        f.write(f"MOTION\nFrames: {args.frames}\nFrame Time: {args.frame_time}\n")
        chunk = "0 0 0 0 0 0\n" * 10000
        left = args.frames
        while left > 0:
            n = min(left, 10000)
            f.write(chunk if n == 10000 else "0 0 0 0 0 0\n" * n)
            left -= n
    print(f"{args.out}: {joints} joints, {args.frames} frames", file=sys.stderr)


if __name__ == "__main__":
    main()

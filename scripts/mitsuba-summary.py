#!/usr/bin/env python3
"""The README's table of wisp against Mitsuba 3, printed from docs/mitsuba-check.md (the output
of scripts/mitsuba-check.sh): per scene the relative difference of the means and its z per
channel, the per-pixel p values and the verdict.

    python3 scripts/mitsuba-summary.py docs/mitsuba-check.md
"""
import re
import sys


def main(path):
    text = open(path, encoding="utf-8").read()
    print("| scene | wisp / Mitsuba - 1 (z), R G B | per pixel: p of \\|t\\| > 3, mean t^2, max \\|t\\| | verdict |")
    print("| --- | --- | --- | --- |")
    for block in text.split("### ")[1:]:
        title = block.split(":", 1)[0].strip()
        means = re.findall(r"^\| [RGB] \| [^|]+\| [^|]+\| ([^|]+)\| [^|]+\| ([^|]+)\|", block, re.M)
        ps = re.findall(r"^\| (?:\\\|t\\\| > 3|mean t\^2|max \\\|t\\\|) \|[^|]+\|[^|]+\| ([0-9.]+) \|",
                        block, re.M)
        verdict = re.search(r"Verdict: means (\w+)[^;]*; pixels (\w+)", block)
        if not means or not verdict:
            continue
        cells = ", ".join(f"{d.strip()} ({z.strip()})" for d, z in means)
        v = f"means {verdict.group(1).lower()}, pixels {verdict.group(2).lower()}"
        print(f"| {title} | {cells} | {', '.join(ps)} | {v} |")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "docs/mitsuba-check.md")

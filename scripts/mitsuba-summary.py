#!/usr/bin/env python3
"""The README's table of wisp against Mitsuba 3, printed from docs/mitsuba-check.md (the output
of scripts/mitsuba-check.sh): per scene the relative difference of the means and its p per
channel (Welch's t, Student's p), the block test's smallest p and its corrected p, and the
verdict of the report's Holm procedure (the negative control, outside that family: its own).

    python3 scripts/mitsuba-summary.py docs/mitsuba-check.md
"""
import re
import sys


def main(path):
    text = open(path, encoding="utf-8").read()
    blocks = text.split("### ")[1:]
    verdicts = {}
    for block in blocks:
        if block.startswith("Verdicts"):
            for title, verdict in re.findall(r"^\| ([^|]+?) \| [^|]+\| [^|]+\| ([^|]+?) \|$", block, re.M):
                verdicts[title] = verdict
    print("| scene | wisp / Mitsuba - 1 (p), R G B | blocks: smallest p, corrected | verdict |")
    print("| --- | --- | --- | --- |")
    for block in blocks:
        title = block.split(":", 1)[0].strip()
        means = re.findall(r"^\| [RGB] \| [^|]+\| [^|]+\| ([^|]+)\| [^|]+\| [^|]+\| [^|]+\| ([^|]+)\|", block, re.M)
        b = re.search(r"smallest p ([0-9][0-9.e-]*[0-9]), corrected \(Sidak\) ([0-9][0-9.e-]*[0-9])", block)
        if not means or not b:
            continue
        verdict = verdicts.get(title)
        if verdict is None:
            own = re.search(r"Verdict on its own[^:]*: ([^.]+)\.", block)
            verdict = (own.group(1) + " (on its own)") if own else "?"
        cells = ", ".join(f"{d.strip()} ({p.strip()})" for d, p in means)
        short = title.replace(" by wisp export --mitsuba", "").split(":")[0]
        print(f"| {short} | {cells} | {b.group(1)}, {b.group(2)} | {verdict} |")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "docs/mitsuba-check.md")

#!/usr/bin/env python3
"""The summary table of wisp against Mitsuba 3, written into the report it is computed from
(docs/results/mitsuba-check.md, the output of scripts/mitsuba-check.sh): per scene the relative
difference of the means and its p per channel (Welch's t, Student's p), the block test's smallest
p and its corrected p, and the verdict of the report's Holm procedure (the negative control,
outside that family: its own). The table goes into a "Summary" section before the first scene
(replaced if present); nothing else is written.

    python3 scripts/mitsuba-summary.py [docs/results/mitsuba-check.md]
"""
import re
import sys

BEGIN = "<!-- summary: scripts/mitsuba-summary.py -->"
END = "<!-- end of summary -->"


def summary(text):
    blocks = text.split("### ")[1:]
    verdicts = {}
    for block in blocks:
        if block.startswith("Verdicts"):
            for title, verdict in re.findall(r"^\| ([^|]+?) \| [^|]+\| [^|]+\| ([^|]+?) \|$", block, re.M):
                verdicts[title] = verdict
    out = [
        BEGIN,
        "## Summary",
        "",
        "From the sections below (`scripts/mitsuba-summary.py` writes this one); in parentheses the p",
        "of each channel's mean:",
        "",
        "| scene | wisp / Mitsuba - 1 (p), R G B | blocks: smallest p, corrected | verdict |",
        "| --- | --- | --- | --- |",
    ]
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
        out.append(f"| {short} | {cells} | {b.group(1)}, {b.group(2)} | {verdict} |")
    out += [END, ""]
    return out


def main(path):
    lines = open(path, encoding="utf-8").read().splitlines()
    if BEGIN in lines:
        start, end = lines.index(BEGIN), lines.index(END) + 1
        if end < len(lines) and not lines[end]:
            end += 1
    else:
        start = next(i for i, l in enumerate(lines) if l.startswith("### "))
        end = start
    rest = "\n".join(lines[:start] + lines[end:])
    lines[start:end] = summary(rest)
    with open(path, "w", encoding="utf-8") as f:
        f.write("\n".join(lines) + "\n")
    print(f"wrote the summary into {path}")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "docs/results/mitsuba-check.md")

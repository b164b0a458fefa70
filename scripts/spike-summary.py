#!/usr/bin/env python3
"""The compact "Spike remedies" table, written into the results file it is computed from (the
output of scripts/spike-remedies.sh): relMSE at 6 s / at 30 s per configuration and scene, with
the image mean's error at 30 s. The table goes into a "Summary" section of that file (replaced
if present, else inserted before the full table); nothing else is written.

    scripts/spike-summary.py [docs/results/spike-remedies.md]
"""
import sys

BEGIN = "<!-- summary: scripts/spike-summary.py -->"
END = "<!-- end of summary -->"


def summary(lines):
    rows = {}
    scenes, configs = [], []
    for line in lines:
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) != 7 or not cells[1].isdigit():
            continue
        scene, t, config, relmse, _spikes, bias, _passes = cells
        scene, config = scene.strip("`"), config.strip("`")
        if scene not in scenes:
            scenes.append(scene)
        if config not in configs:
            configs.append(config)
        rows[(scene, config, int(t))] = (float(relmse), bias)
    out = [
        BEGIN,
        "## Summary",
        "",
        "relMSE at 6 s / at 30 s (the image mean's error at 30 s against the reference), from the",
        "table below (`scripts/spike-summary.py` writes this section):",
        "",
        "| configuration | " + " | ".join(f"`{s}`" for s in scenes) + " |",
        "| --- |" + " ---: |" * len(scenes),
    ]
    for config in configs:
        cells = []
        for scene in scenes:
            six, thirty = rows.get((scene, config, 6)), rows.get((scene, config, 30))
            if six is None or thirty is None:
                cells.append("")
                continue
            cells.append(f"{six[0]:.1e} / {thirty[0]:.1e} ({thirty[1]})")
        out.append(f"| `{config}` | " + " | ".join(cells) + " |")
    out += [END, ""]
    return out


def main(path):
    lines = open(path, encoding="utf-8").read().splitlines()
    if BEGIN in lines:
        start, end = lines.index(BEGIN), lines.index(END) + 1
        if end < len(lines) and not lines[end]:
            end += 1
    else:
        start = next(i for i, l in enumerate(lines) if i > 0 and l.startswith("| "))
        end = start
    lines[start:end] = summary(lines[:start] + lines[end:])
    with open(path, "w", encoding="utf-8") as f:
        f.write("\n".join(lines) + "\n")
    print(f"wrote the summary into {path}")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "docs/results/spike-remedies.md")

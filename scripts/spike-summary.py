#!/usr/bin/env python3
"""The README's compact "Spike remedies" table from the output of scripts/spike-remedies.sh:
relMSE at 6 s / at 30 s per configuration and scene, with the image mean's error at 30 s.

    scripts/spike-summary.py docs/spike-remedies.md
"""
import sys

rows = {}
scenes, configs = [], []
for line in open(sys.argv[1]):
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

print("| configuration | " + " | ".join(f"`{s}`" for s in scenes) + " |")
print("| --- |" + " ---: |" * len(scenes))
for config in configs:
    cells = []
    for scene in scenes:
        six, thirty = rows.get((scene, config, 6)), rows.get((scene, config, 30))
        if six is None or thirty is None:
            cells.append("")
            continue
        cells.append(f"{six[0]:.1e} / {thirty[0]:.1e} ({thirty[1]})")
    print(f"| `{config}` | " + " | ".join(cells) + " |")

#!/usr/bin/python3
"""Plots docs/accuracy.csv (written by accuracy_bench): error against time, one point per method,
one panel per scene, log axes. Usage: /usr/bin/python3 bench/render/plot_accuracy.py CSV PNG [normal]

Left-hand axis of each panel: mean hit-distance error in voxels (over pixels where the method and
the oracle hit the same sheet); the x axis: CPU time per frame relative to exact (double) in the
same run. Points where the method also gets pixels wrong (wrong hit or miss) are drawn hollow and
labelled with that percentage. With the third argument `normal` the y axis is the mean normal-angle
error in degrees instead (over the same pixels).
"""
import csv
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.ticker import FixedLocator, NullFormatter, NullLocator  # noqa: E402


def main(csv_path, png_path, what="distance"):
    column, floor, ylabel, title = {
        "distance": ("err_mean_vox", 1e-17, "mean hit-distance error (voxels)", "error"),
        "normal": ("normal_mean_deg", 1e-17, "mean normal-angle error (degrees)", "normal error"),
    }[what]
    rows = list(csv.DictReader(open(csv_path)))
    scenes = []
    for r in rows:
        if r["scene"] not in scenes:
            scenes.append(r["scene"])
    methods = []
    for r in rows:
        if r["method"] not in methods:
            methods.append(r["method"])
    markers = "o^sv<>DPX*hd"
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    style = {m: (markers[i % len(markers)], colours[i % len(colours)]) for i, m in enumerate(methods)}

    cols = min(3, len(scenes))
    nrows = (len(scenes) + cols - 1) // cols
    fig, axes = plt.subplots(nrows, cols, figsize=(5.2 * cols, 4.3 * nrows), squeeze=False)
    for k, scene in enumerate(scenes):
        ax = axes[k // cols][k % cols]
        for r in rows:
            if r["scene"] != scene:
                continue
            m = r["method"]
            x = float(r["time_vs_exact"])
            y = max(float(r[column]), floor)  # log axis: exact-double sits near 1e-15
            wrong = float(r["wrong_pct"])
            mk, col = style[m]
            ax.scatter([x], [y], marker=mk, s=55,
                       facecolors=col if wrong == 0 else "none", edgecolors=col,
                       label=m if k == 0 else None, zorder=3)
            if wrong > 0:
                ax.annotate(f"{wrong:.2g}%", (x, y), textcoords="offset points", xytext=(5, 4),
                            fontsize=7, color=col)
        ax.set_xscale("log")
        ax.set_yscale("log")
        # Plain tick labels on the (narrow) time axis; log minor labels would overlap.
        xs = [float(r["time_vs_exact"]) for r in rows if r["scene"] == scene]
        ticks = [t for t in (0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.25, 1.5, 2.0, 2.5, 3.0, 4.0)
                 if min(xs) / 1.15 <= t <= max(xs) * 1.15]
        ax.xaxis.set_major_locator(FixedLocator(ticks))
        ax.xaxis.set_major_formatter(matplotlib.ticker.FixedFormatter([f"{t:g}" for t in ticks]))
        ax.xaxis.set_minor_locator(NullLocator())
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_title(f"{scene} (iso {float(next(r['isovalue'] for r in rows if r['scene'] == scene)):g})")
        ax.set_xlabel("CPU time per frame / exact (double), same run")
        ax.set_ylabel(ylabel)
        ax.grid(True, which="both", alpha=0.3)
    for k in range(len(scenes), nrows * cols):
        axes[k // cols][k % cols].axis("off")
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower right", ncol=2, fontsize=8,
               title="method (hollow: some pixels wrong, % shown)", title_fontsize=8)
    fig.suptitle(f"Isosurface intersection: {title} against time (512x512, one thread)")
    fig.tight_layout()
    fig.savefig(png_path, dpi=110)
    print(f"wrote {png_path}")


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], *sys.argv[3:4])

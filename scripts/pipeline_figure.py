"""The picture of one step on the architecture page: which process acts in which phase, and
the products handed from process to process, read from a built simulation of a scene.

    python scripts/pipeline_figure.py [scene] [out.png]     (default: winter, docs/pipeline.png)
"""

import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import FancyArrowPatch  # noqa: E402

import floesim  # noqa: E402

PHASES = [("add_forces", "add forces"), ("integrate", "integrate"), ("constrain", "constrain"),
          ("before_processes", "settle"), ("process", "process"), ("after_processes", "restore"),
          ("diagnostics", "diagnostics"), ("summary", "summary")]


def main(scene="winter", out="docs/pipeline.png"):
    sim = floesim.Simulation(floesim.compose([f"scene={scene}", "floes.count=12"]), output=False)
    plugins = sim.plugins
    rows = {p.key: i for i, p in enumerate(plugins)}
    n = len(plugins)
    fig, ax = plt.subplots(figsize=(11, 0.42 * n + 1.6))
    ax.set_xlim(-2.6, len(PHASES) + 4.2)
    ax.set_ylim(n - 0.4, -1.4)
    ax.axis("off")
    for j, (_, label) in enumerate(PHASES):
        ax.text(j, -1.0, label, ha="center", va="bottom", rotation=30, fontsize=9)
        ax.axvline(j, color="0.92", lw=6, zorder=0)
    for p in plugins:
        i = rows[p.key]
        every = repr(sim.schedules[p.key]).replace("IterationInterval(1)", "every step") \
            .replace("TimeInterval(", "every ").replace("IterationInterval(", "every ").rstrip(")")
        ax.text(-0.5, i, f"{p.key}", ha="right", va="center", fontsize=9, weight="bold")
        ax.text(-0.5, i + 0.32, every, ha="right", va="center", fontsize=6.5, color="0.4")
        for j, (hook, _) in enumerate(PHASES):
            if hasattr(p, f"floesim_{hook}"):
                ax.plot(j, i, "o", ms=7, color="tab:blue")
    # products: an arc from the provider's row to each consumer's, right of the phases
    x0 = len(PHASES) - 0.2
    colours = ["tab:red", "tab:green", "tab:purple", "tab:orange", "tab:brown"]
    for k, (product, provider, users) in enumerate(sim.products.table()):
        colour = colours[k % len(colours)]
        x = x0 + 0.55 * k
        src = rows[provider]
        ax.text(x, -0.75, product, rotation=30, fontsize=8, color=colour, ha="left", va="bottom")
        ax.plot([x - 0.12, x], [src, src], color=colour, lw=2)
        for user in [u.strip() for u in users.split(",") if u.strip() in rows]:
            dst = rows[user]
            ax.add_patch(FancyArrowPatch((x, src), (x, dst), arrowstyle="-|>", mutation_scale=9, color=colour,
                                         lw=1.2, connectionstyle="arc3,rad=0.0"))
            ax.plot([x, x + 0.1], [dst, dst], color=colour, lw=1)
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    fig.text(0.01, 0.01, f"One step of scene={scene}: the phases run left to right, each on the processes due (rows, "
             "in pipeline order);\nproducts (arrows) go from their provider to each consumer; an upward arrow: the consumer "
             "takes what was made before (at start, or on the step before).", fontsize=8.5, va="bottom")
    fig.savefig(out, dpi=110)
    print(f"wrote {out}")


if __name__ == "__main__":
    main(*sys.argv[1:])

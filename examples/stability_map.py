# %% [markdown]
# # The report's cloth stability experiment, from Python
#
# The course report (§2) raised the cloth's stiffness until it "just explodes": stable at
# k x 30, exploding at k x 50 with explicit Euler at h = 0.0166 s. This notebook-style script
# (cells marked `# %%`; run it whole with `python examples/stability_map.py`, or cell by cell
# in an editor that knows the marks) repeats that sweep for every cloth integrator through the
# `vsim` Python package and draws the stability map that `cargo xtask verify` draws as
# `docs/charts/cloth_stability.svg`: simulated time until the run diverges, per integrator
# and stiffness factor, the clip's length meaning "survived".
#
# Output: `target/examples/stability_map.png` (and `.csv`). `VSIM_EXAMPLE_CLIP=20` shortens the
# clip (CI runs it so); the default is the chart's 60 s.

# %%
import csv
import os
import pathlib
import time
import tomllib

import matplotlib

matplotlib.use("Agg")  # headless: no display needed
import matplotlib.pyplot as plt
import numpy as np
import vsim

REPO = pathlib.Path(__file__).resolve().parents[1]
OUT = REPO / "target" / "examples"
CLIP = float(os.environ.get("VSIM_EXAMPLE_CLIP", "60"))

# %% The report's scene: its cloth (21 x 21, 2 m x 4 m, 0.5 kg, k = 0.5) falling onto a cuboid.
with open(REPO / "scenes" / "cloth_cuboid.toml", "rb") as f:
    scene = tomllib.load(f)
dt = scene["world"]["dt"]
steps = round(CLIP / dt)
scene["world"]["steps"] = steps
integrators = ["explicit_euler", "symplectic_euler", "verlet", "implicit_euler", "bdf2"]
factors = [1, 2, 5, 10, 30, 50, 100, 300, 1000, 2000, 5000]


# %% One run: the time at which it diverged, or the clip's length if it did not.
def time_to_divergence(integrator, factor):
    s = {k: dict(v) if isinstance(v, dict) else v for k, v in scene.items()}
    s["cloth"] = dict(scene["cloth"], integrator=integrator, stiffness_factor=float(factor))
    world = vsim.World.from_dict(s, name=f"cloth_cuboid {integrator} x{factor}")
    try:
        world.step(steps)
    except vsim.DivergedError as e:
        assert e.subsystem == "cloth"
        return e.time
    return CLIP


t0 = time.perf_counter()
rows = []
for integrator in integrators:
    for factor in factors:
        td = time_to_divergence(integrator, factor)
        rows.append((integrator, factor, td))
print(f"{len(rows)} runs of {steps} steps in {time.perf_counter() - t0:.1f} s")

# %% What the report saw, and what the sweep says about it.
td = {(i, f): t for i, f, t in rows}
for i in integrators:
    survived = [f for f in factors if td[(i, f)] >= CLIP]
    print(f"{i:17s} survives the {CLIP:g} s clip at factors {survived}")
# The implicit methods are unconditionally stable: they survive every factor.
assert all(td[("implicit_euler", f)] >= CLIP for f in factors)
assert all(td[("bdf2", f)] >= CLIP for f in factors)
# Explicit Euler is the least stable: it diverges at the lowest factor of all methods.
first_failure = {i: min([f for f in factors if td[(i, f)] < CLIP], default=np.inf) for i in integrators}
assert first_failure["explicit_euler"] == min(first_failure.values())
# Symplectic Euler and velocity Verlet are stable while h w_max < 2: the largest
# eigenfrequency of this cloth (power iteration, docs/charts/README.md) puts the limit at
# x1408, between the sweep's x1000 and x2000.
for i in ["symplectic_euler", "verlet"]:
    assert td[(i, 1000)] >= CLIP > td[(i, 2000)], i

# %% The chart.
OUT.mkdir(parents=True, exist_ok=True)
with open(OUT / "stability_map.csv", "w", newline="") as f:
    w = csv.writer(f)
    w.writerow(["integrator", "k_factor", "time_to_divergence_s"])
    w.writerows(rows)
fig, ax = plt.subplots(figsize=(7, 4.5))
for i, marker in zip(integrators, "osD^v"):
    ax.plot(factors, [td[(i, f)] for f in factors], marker=marker, label=i.replace("_", " "))
ax.set_xscale("log")
ax.set_xlabel("stiffness factor (k / 0.5) [-]")
ax.set_ylabel(f"time to divergence [s] ({CLIP:g} = survived the clip)")
ax.set_ylim(0, CLIP * 1.05)
ax.set_title(f"Cloth integrators: stability map (h = {dt} s, the report's cloth on the cuboid)", fontsize=10)
ax.axvspan(30, 50, color="0.9", zorder=0, label="report: x30 stable, x50 explodes")
ax.legend(loc="lower left", fontsize=8)
fig.tight_layout()
fig.savefig(OUT / "stability_map.png", dpi=110)
print(f"wrote {OUT / 'stability_map.png'}")

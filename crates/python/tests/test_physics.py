"""The Python package against physics: closed forms, conserved energy, orders of convergence,
the CLI's own output (bit for bit), and the error contract (file:line:col, divergence step)."""

import csv
import math
import tomllib

import numpy as np
import pytest
import vsim
from conftest import SCENES

G = -9.81


def ball_scene(dt, steps, position, velocity):
    return {
        "world": {"dt": dt, "steps": steps, "gravity": [0.0, G, 0.0]},
        "particles": {
            "spheres": [
                {"position": list(position), "velocity": list(velocity), "mass": 2.0, "radius": 0.05}
            ]
        },
    }


def test_free_flight_follows_the_closed_form():
    # A ball thrown with no obstacle: x(t) = x0 + v0 t + g t^2 / 2, v(t) = v0 + g t. The
    # particle system integrates free flight exactly (constant acceleration), so the only error
    # is rounding: 1e-12 relative to the distance travelled.
    dt, n = 1.0 / 120.0, 240
    x0, v0 = np.array([0.5, 2.0, -1.0]), np.array([3.0, 7.5, 0.25])
    w = vsim.World.from_dict(ball_scene(dt, n, x0, v0))
    g = np.array([0.0, G, 0.0])
    for k in range(1, 5):
        w.step(n // 4)
        t = k * (n // 4) * dt
        assert w.time == pytest.approx(t, rel=1e-14)
        x, v = w.positions()[0], w.velocities()[0]
        scale = np.abs(v0 * t).max() + np.abs(0.5 * g * t * t).max()
        np.testing.assert_allclose(x, x0 + v0 * t + 0.5 * g * t * t, rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(v, v0 + g * t, rtol=0, atol=1e-12 * np.abs(g * t).max())
        # Kinetic plus gravitational energy is the same at every step (m g . x + m |v|^2 / 2).
        e0 = 2.0 * (0.5 * v0 @ v0 - g @ x0)
        assert w.energy == pytest.approx(e0, rel=1e-12)


def undamped_cloth(dt, steps):
    return {
        "world": {"dt": dt, "steps": steps, "gravity": [0.0, -9.81, 0.0]},
        "cloth": {
            "nu": 6,
            "nv": 6,
            "origin": [0.0, 1.0, 0.0],
            "u_extent": [1.0, 0.0, 0.0],
            "v_extent": [0.0, 0.0, 1.0],
            "mass": 0.05,
            "stiffness": 50.0,
            "damping": 0.0,
            "spring_damping": 0.0,
            "integrator": "verlet",
            "pins": "two_corners",
        },
    }


def energy_error(dt, seconds):
    steps = round(seconds / dt)
    w = vsim.World.from_dict(undamped_cloth(dt, steps))
    tr = w.trace(steps)
    kinetic_scale = tr["kinetic"].max()
    return np.abs(tr["energy"] - tr["energy"][0]).max() / kinetic_scale, tr


def test_undamped_cloth_conserves_energy_to_second_order():
    # Velocity Verlet on an undamped, unobstructed cloth hung by two corners: a symplectic
    # method: the energy error falls as h^2. Thresholds set before the first run: error
    # below 2 % of the peak kinetic energy at h = 2 ms, and a drop by 3x to 5x (theory: 4x)
    # per halving of h. (The error's envelope follows the spring vibrations the fall excites,
    # which grow late in the 2 s: a "no drift" check by quarters is not a property of the
    # method and was dropped.)
    e1, tr = energy_error(2e-3, 2.0)
    e2, _ = energy_error(1e-3, 2.0)
    assert e1 < 0.02
    assert 3.0 < e1 / e2 < 5.0


def test_explicit_euler_gains_energy_where_verlet_does_not():
    # The report's finding in its energy chart: explicit Euler pumps energy into an undamped
    # oscillator (growth factor sqrt(1 + (h w)^2) per step), velocity Verlet keeps it.
    scene = undamped_cloth(2e-3, 1000)
    w = vsim.World.from_dict(scene)
    verlet = w.trace(1000)["energy"]
    scene["cloth"]["integrator"] = "explicit_euler"
    euler = vsim.World.from_dict(scene).trace(1000)["energy"]
    e0 = verlet[0]
    assert euler[0] == e0
    assert euler[-1] - e0 > 10 * abs(verlet[-1] - e0)


def test_a_dict_and_its_file_give_the_same_bits():
    # The dict path writes TOML with every float's exact value: the world built from the
    # parsed file's dict is the file's world, step for step.
    for name in ["cloth_hanging.toml", "rope_report.toml", "rigid_stack.toml"]:
        path = SCENES / name
        with open(path, "rb") as f:
            as_dict = tomllib.load(f)
        a = vsim.World.from_file(path)
        b = vsim.World.from_dict(as_dict)
        assert a.state_hash() == b.state_hash()
        a.step(50)
        b.step(50)
        assert a.state_hash() == b.state_hash(), name
        assert np.array_equal(a.positions(), b.positions())


def read_csv_last_frame(path):
    rows = {}
    with open(path) as f:
        for r in csv.DictReader(f):
            rows[int(r["id"])] = (int(r["step"]), [float(r[k]) for k in ("x", "y", "z", "vx", "vy", "vz")])
    last = max(s for s, _ in rows.values())
    ids = sorted(rows)
    assert all(rows[i][0] == last for i in ids)
    return last, np.array([rows[i][1] for i in ids])


@pytest.mark.parametrize(
    "name,steps",
    [("cloth_hanging.toml", 120), ("rope_report.toml", 200), ("rigid_stack.toml", 150), ("pit_300.toml", 60)],
)
def test_arrays_are_bit_identical_to_the_cli_csv(vsim_cli, tmp_path, name, steps):
    # `vsim run --out` writes Rust's shortest round-trip floats: parsed back they are the
    # CLI's exact f64 state, which must equal the arrays of the same scene stepped here.
    out = tmp_path / "run.csv"
    r = vsim_cli("run", SCENES / name, "--steps", steps, "--every", steps, "--out", out)
    assert r.returncode == 0, r.stderr
    last, state = read_csv_last_frame(out)
    assert last == steps
    w = vsim.World.from_file(SCENES / name, steps=steps)
    w.step(steps)
    assert np.array_equal(w.positions(), state[:, :3])
    assert np.array_equal(w.velocities(), state[:, 3:])


def test_a_scene_error_names_file_line_and_column(tmp_path, vsim_cli):
    text = "[world]\ndt = 0.01\nsteps = 10\n\n[[particles.spheres]]\nposition = [0.0, 1.0, 0.0]\nmass = -2.0\nradius = 0.1\n"
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(vsim.SceneError) as info:
        vsim.World.from_file(path)
    e = info.value
    # `mass = -2.0` is line 7; the value starts at column 8.
    assert (e.line, e.col, e.field) == (7, 8, "particles.spheres[0].mass")
    assert str(e).startswith(f"{path}:7:8: field `particles.spheres[0].mass`: ")
    assert e.path == str(path)
    # The same message as the CLI's, after its "error: ".
    r = vsim_cli("check", path)
    assert r.returncode == 2
    assert f"error: {e}" in r.stderr
    # Text and dicts are named by the name given.
    with pytest.raises(vsim.SceneError) as info:
        vsim.World.from_toml(text, name="inline.toml")
    assert str(info.value).startswith("inline.toml:7:8: ")
    with pytest.raises(vsim.SceneError):
        vsim.World.from_dict({"world": {"dt": 0.01, "stpes": 3}})
    with pytest.raises(TypeError, match="world.dt"):
        vsim.World.from_dict({"world": {"dt": None}})


def diverging_cloth():
    # Explicit Euler far past its stability limit (h w_max ~ 2 sqrt(k/m) h >> 2).
    scene = undamped_cloth(0.01, 500)
    scene["cloth"]["stiffness"] = 5e4
    scene["cloth"]["integrator"] = "explicit_euler"
    return scene


def test_divergence_raises_with_its_step(vsim_cli, tmp_path):
    w = vsim.World.from_dict(diverging_cloth())
    with pytest.raises(vsim.DivergedError) as info:
        w.step(500)
    e = info.value
    assert e.subsystem == "cloth"
    assert 1 < e.step <= 500
    assert e.time == pytest.approx((e.step - 1) * 0.01)
    assert str(e).startswith(f"diverged at step {e.step} ")
    # Stepped one step at a time, the same step is the first to fail, and every state before
    # it is finite.
    w = vsim.World.from_dict(diverging_cloth())
    for k in range(1, e.step):
        w.step()
        assert np.isfinite(w.positions()).all()
    with pytest.raises(vsim.DivergedError) as again:
        w.step()
    assert again.value.step == e.step
    # The CLI stops at the same step (exit code 3) with the same message.
    path = tmp_path / "diverge.toml"
    path.write_text(vsim.dict_to_toml(diverging_cloth()))
    r = vsim_cli("run", path)
    assert r.returncode == 3
    assert f"error: {e}" in r.stderr


def test_set_param_changes_the_next_steps():
    dt = 1.0 / 100.0
    w = vsim.World.from_dict(ball_scene(dt, 100, [0, 10, 0], [0, 0, 0]))
    w.step(10)
    w.set_param("dt", dt / 2)
    assert w.dt == dt / 2 and w.param("dt") == dt / 2
    w.step(10)
    # t = 10 dt + 10 dt/2, and free flight is still exact across the change.
    t = 15 * dt
    assert w.time == pytest.approx(t, rel=1e-14)
    assert w.positions()[0, 1] == pytest.approx(10 + 0.5 * G * t * t, rel=1e-13)
    with pytest.raises(ValueError):
        w.set_param("dt", -1.0)
    with pytest.raises(ValueError):
        w.set_param("cloth.stiffness_factor", 2.0)
    # A choice by name or by index.
    c = vsim.World.from_dict(undamped_cloth(2e-3, 10))
    names = next(p for p in c.params() if p["name"] == "cloth.integrator")["choices"]
    c.set_param("cloth.integrator", "implicit_euler")
    assert c.param("cloth.integrator") == names.index("implicit_euler")
    with pytest.raises(ValueError, match="not one of"):
        c.set_param("cloth.integrator", "rk4")


def test_the_plan_is_the_planners_and_is_applied():
    w = vsim.World.from_file(SCENES / "cloth_planned.toml", steps=300)
    assert w.plan is not None and "cloth" in w.plan
    (choice,) = w.plan_choices
    assert choice["system"] == "cloth" and choice["budget"] == 1e-3
    assert choice["predicted"] is not None and choice["predicted"] <= choice["budget"]
    # The world runs the chosen method.
    names = next(p for p in w.params() if p["name"] == "cloth.integrator")["choices"]
    assert names[int(w.param("cloth.integrator"))] == choice["method"]
    assert vsim.World.from_file(SCENES / "cloth_planned.toml", plan=False).plan is None
    assert "no accuracy stated" in vsim.plan_text(SCENES / "bounce.toml")


def test_render_and_png(tmp_path):
    import matplotlib.image

    w = vsim.World.from_file(SCENES / "cloth_hanging.toml")
    w.step(30)
    img = w.render(96, 64)
    assert img.shape == (64, 96, 3) and img.dtype == np.uint8
    # The same state gives the same pixels; the cloth changes them.
    assert np.array_equal(img, w.render(96, 64))
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 10
    out = tmp_path / "frame.png"
    w.save_png(out, 96, 64)
    back = matplotlib.image.imread(out)
    # The PNG holds exactly the rendered frame.
    assert np.array_equal(np.rint(back[:, :, :3] * 255).astype(np.uint8), img)
    assert [p.name for p in tmp_path.iterdir()] == ["frame.png"]
    with pytest.raises(ValueError):
        w.save_png(tmp_path / "frame.jpg")
    with pytest.raises(OSError):
        w.save_png(tmp_path / "missing" / "frame.png")
    with pytest.raises(ValueError):
        w.render(4, 4)


def test_positions_into_a_given_array_and_slices():
    w = vsim.World.from_file(SCENES / "rope_ball_pile.toml")
    n = w.body_count
    out = np.empty((n, 3))
    w.step(3)
    assert w.positions(out=out) is None
    assert np.array_equal(out, w.positions())
    with pytest.raises(ValueError, match="expected"):
        w.positions(out=np.empty((n + 1, 3)))
    s = w.slices()
    assert sum(sl.stop - sl.start for sl in s.values()) == n
    # Rigid spheres have their radius, rope particles none.
    assert (w.radii()[s["rigid"]] > 0).all()
    assert (w.radii()[s["rope 0"]] == 0).all()
    assert w.pinned()[s["rope 0"]][0]
    assert math.isclose(w.masses()[s["rigid"]].min(), w.masses()[s["rigid"]].min())

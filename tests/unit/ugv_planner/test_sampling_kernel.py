"""The sampling planner's loops (ugv_planner/sampling_kernel.py) give what the array forms
give, to the bit: compiled with numba, and as plain Python (their ``py_func``) where numba
is installed; numpy's complex product and absolute spelled out on random inputs."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from protocol.border import fold
from protocol.compiled import fma
from protocol.scenario import Scenario, UgvConfig
from ugv_planner import sampling_kernel as kernel
from ugv_planner import sampling_loops as loops
from ugv_planner.sampling import SamplingParams, SamplingPlanner
from ugv_planner.velocity_space import Obstacles

numba = pytest.importorskip("numba")
ROOT = Path(__file__).resolve().parents[3]
PAPER = ROOT / "compose" / "scenarios" / "paper.toml"
WITHOUT_NUMBA = """
import sys
sys.modules["numba"] = None  # ``import numba`` raises ImportError, as where it is absent
from ugv_planner import sampling_kernel, sampling_loops
print(sampling_kernel.compiled())  # the array forms, numba being absent
sampling_kernel._NUMBA = True  # the probes again, on the loops run as plain Python
sampling_kernel.compiled.cache_clear()
print(sampling_kernel.compiled(), sampling_loops.fma(-0.0, 1.0, -0.0))
"""


def _forms(compiled: Any) -> list[Callable[..., Any]]:
    """The compiled loops and the same loops run by the Python interpreter."""
    return [compiled, compiled.py_func]


def _complex(rng: np.random.Generator, shape: tuple[int, ...], scale: float) -> Any:
    return rng.uniform(-scale, scale, shape) + 1j * rng.uniform(-scale, scale, shape)


def test_numpys_complex_product_and_absolute_are_spelled_out() -> None:
    rng = np.random.default_rng(3)
    a, b = _complex(rng, (400,), 3.0), _complex(rng, (400,), 3.0)
    product, size = a * b, np.abs(a)
    for i in range(a.size):
        ar, ai, br, bi = a[i].real, a[i].imag, b[i].real, b[i].imag
        assert product[i].real == fma(ar, br, -(ai * bi))
        assert product[i].imag == fma(ar, bi, ai * br)
        assert size[i] == loops.magnitude(ar, ai)


@pytest.mark.parametrize("seed", range(6))
def test_rover_rollout_loops_match_the_array_form(seed: int) -> None:
    rng = np.random.default_rng(seed)
    m = 97
    p = rng.uniform(-0.5, 10.5, m) + 1j * rng.uniform(-0.5, 10.5, m)  # some at the wall
    v, target = _complex(rng, (m,), 1.5), _complex(rng, (m,), 1.2)
    target[:5] = 0.0  # standing still
    args = (15, 0.1, 2.0, np.cos(0.15), np.sin(0.15), 1.0, 10.0, 10.0)
    points, end = kernel.rover_rollout_arrays(p, v, target, *args)
    walls = np.concatenate((points.real, points.imag)).ravel()
    assert np.isin(walls, (0.0, 10.0)).any()  # the wall was met
    for form in _forms(kernel._rover_compiled):
        got_points, got_end = form(p, v, target, *args)
        assert np.array_equal(got_points, points)
        assert np.array_equal(got_end, end)


@pytest.mark.parametrize("seed", range(6))
def test_depth_loops_match_the_array_form(seed: int) -> None:
    rng = np.random.default_rng(seed)
    points = np.cumsum(_complex(rng, (60, 15), 0.2), axis=1) + (5 + 5j)
    centres = _complex(rng, (15, 12), 3.0) + (5 + 5j)
    radius = rng.uniform(0.2, 1.5, (15, 12))
    depth = kernel.disc_depth_arrays(points, centres, radius)
    assert depth.any()
    assert not depth.all()
    for form in _forms(kernel._depth_compiled):
        assert np.array_equal(form(points, centres, radius), depth)
    sets = np.concatenate([depth] * 2 + [depth * 0.5] * 3, axis=2)
    mean = sets.reshape(60, 15, 5, 12).sum(axis=2) / 5.0
    for form in _forms(kernel._mean_compiled):
        assert np.array_equal(form(sets, 12), mean)


@pytest.mark.parametrize("n", [1, 2, 7, 8, 10, 17, 50])
def test_weighted_sum_loops_add_up_in_einsums_order(n: int) -> None:
    rng = np.random.default_rng(n)
    depth = np.maximum(rng.normal(0.0, 1.0, (40, 15, n)), 0.0)
    weight = np.power(0.2, np.arange(1, 16) * 0.1)
    dense = np.einsum("mkn,k->m", depth, weight)
    assert np.array_equal(kernel.weighted_sum(depth, weight), dense)
    if n > 1:  # one track: einsum's dot product, which the loops leave to it
        for form in _forms(kernel._weighted_compiled):
            assert np.array_equal(form(depth, weight), dense)


def test_the_loops_run_only_where_the_probes_agree() -> None:
    assert kernel.compiled()  # numba is installed and this machine's numpy agrees


def _planner(model: str) -> SamplingPlanner:
    scenario = Scenario(waypoints=((18.0, 18.0),), ugv=UgvConfig(model=model))
    return SamplingPlanner(scenario, SamplingParams())


def _obstacles(rng: np.random.Generator, n: int) -> Obstacles:
    sigma_v = np.where(rng.uniform(size=n) < 0.5, 0.0, rng.uniform(0.0, 0.3, n))
    return Obstacles(rng.uniform(0.0, 20.0, (n, 2)), rng.uniform(-1.5, 1.5, (n, 2)),
                     rng.uniform(0.2, 0.6, n), rng.uniform(0.0, 0.2, n), sigma_v,
                     np.arange(n, dtype=np.int64))


def test_without_numba_the_python_loops_pass_the_probes_keeping_signed_zeros() -> None:
    # a fresh interpreter (in this checkout), so the loops' modules import without numba;
    # the fallback fma gives -0 for -0 + -0, as the hardware's does
    done = subprocess.run([sys.executable, "-c", WITHOUT_NUMBA], cwd=ROOT,
                          capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["False", "True", "-0.0"]


@pytest.mark.parametrize("seed", range(6))
def test_centres_gap_discs_and_arrival_loops_match_the_array_forms(seed: int) -> None:
    rng = np.random.default_rng(seed)
    planner, o = _planner("kinematic"), _obstacles(rng, 9)
    accel, age = rng.uniform(-0.8, 0.8, (9, 2)), float(rng.uniform(0.0, 0.4))
    p, tau = planner._p, planner._tau
    gain = planner._gain(o)
    # the array forms: the planner's own, numba or not
    free = planner._predict(o, accel, age)
    folded = fold(free, o.radius[None, :, None], planner._size - o.radius[None, :, None])[0]
    centres = folded[..., 0] + 1j * folded[..., 1]
    assert (free != folded).any()  # some prediction was mirrored at the border
    size = (float(planner._size[0]), float(planner._size[1]))
    for form in _forms(kernel._centres_compiled):
        got = form(o.p, o.v, accel, o.radius, gain, tau, age, p.accel_horizon,
                   planner._obstacle_speed, *size)
        assert np.array_equal(got, centres)
    robot, ends = np.array([9.0, 11.0]), _complex(rng, (97,), 0.2) + (9 + 11j)
    dx, dy = o.p[:, 0] - robot[0], o.p[:, 1] - robot[1]
    scale = gain * p.step
    ex = (o.v[:, 0] * scale)[None, :] - (ends.real - robot[0])[:, None]
    ey = (o.v[:, 1] * scale)[None, :] - (ends.imag - robot[1])[:, None]
    s = np.clip(-(dx * ex + dy * ey) / ((ex * ex + ey * ey) + 1e-12), 0.0, 1.0)
    gap = np.sqrt((dx + s * ex) ** 2 + (dy + s * ey) ** 2)
    for form in _forms(kernel._gap_compiled):
        assert np.array_equal(form(robot[0], robot[1], ends, o.p, o.v, scale), gap)
    seen = tau[:, None] + age
    for with_velocity in (True, False):
        spread = (p.z * np.sqrt(o.sigma_p ** 2 + (o.sigma_v * seen) ** 2) if with_velocity
                  else p.z * o.sigma_p)
        disc = o.radius + 0.25 + 0.1 + 0.2 + spread + 0.5 * p.accel * seen * seen
        for form in _forms(kernel._disc_compiled):
            got = form(o.radius, o.sigma_p, o.sigma_v, tau, age, 0.25, 0.1, 0.2, p.z,
                       0.5 * p.accel, with_velocity)
            assert np.array_equal(got, disc)


def test_kinematic_rollout_and_arrival_loops_match_the_array_forms() -> None:
    rng = np.random.default_rng(11)
    p0 = np.full(97, 0.3 + 19.5j)
    target = _complex(rng, (97,), 1.0)
    h, steps = 0.1, 15
    free = p0[:, None] + target[:, None] * (h * np.arange(1, steps + 1))
    kept = np.clip(free.real, 0.0, 20.0) + 1j * np.clip(free.imag, 0.0, 20.0)
    assert (kept != free).any()
    for form in _forms(kernel._kinematic_compiled):
        assert np.array_equal(form(p0, target, steps, h, 20.0, 20.0), kept)
    tau, goal, tolerance, speed = h * np.arange(1, steps + 1), (0.9 + 19.0j), 0.3, 1.0
    remaining = np.sqrt((kept.real - goal.real) ** 2 + (kept.imag - goal.imag) ** 2)
    reached = remaining <= tolerance
    assert reached.any()
    assert not reached.any(axis=1).all()
    first = np.where(reached.any(axis=1), tau[reached.argmax(axis=1)], np.inf)
    arrival = np.minimum(first, tau[-1] + remaining[:, -1] / speed)
    for form in _forms(kernel._arrival_compiled):
        assert np.array_equal(form(kept, goal.real, goal.imag, tau, tolerance, speed),
                              arrival)


@pytest.mark.parametrize("model", ["kinematic", "rover"])
def test_planner_chooses_the_same_setpoints_with_and_without_the_loops(
        model: str, monkeypatch: pytest.MonkeyPatch) -> None:
    from compose.run.inprocess import run_episode
    from protocol.scenario import load_scenario, with_overrides
    scenario = with_overrides(load_scenario(PAPER), {
        "seed": 2, "planner.name": "sampling", "ugv.model": model,
        "sensor.perception": "tracker"})
    result = run_episode(scenario, record=True)
    assert result.recording is not None
    frames = list(zip(result.recording.truths, result.recording.tracks, strict=False))

    def plans() -> list[tuple[float, float, int]]:
        planner = SamplingPlanner(scenario, SamplingParams())
        out = []
        for truth, tracks in frames:
            cmd, state = planner.plan(tracks, truth.ugv, truth.tick, truth.t)
            out.append((cmd.vx, cmd.vy, state.most_critical_obstacle))
        return out

    compiled = plans()
    import ugv_planner.sampling as sampling
    monkeypatch.setattr(sampling, "compiled", lambda: False)
    monkeypatch.setattr(kernel, "compiled", lambda: False)
    arrays = plans()
    assert compiled == arrays
    assert len({c[:2] for c in compiled}) > 3  # the planner did turn

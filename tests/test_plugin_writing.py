"""What a plugin writer relies on: a process placed by one override, a criterion that needs no
stress, children that move on as parts of their rigid parent."""

import re

import numpy as np
import pytest
import shapely

import floesim
from floesim.engine import products as floesim_products
from floesim.engine.config import pipeline_order
from floesim.errors import ConfigError, FloeError
from floesim.plugins.fracture import FractureCriterion
from conftest import square


def _order(overrides):
    return pipeline_order(floesim.compose(overrides))


def test_a_process_named_by_its_place_runs_there():
    base = _order([])
    i = base.index("integrator")
    assert _order(["+tracer={_target_: my_plugins.Tracer, after: integrator}"]) == \
        base[:i + 1] + ["tracer"] + base[i + 1:]
    assert _order(["+tracer={_target_: my_plugins.Tracer, before: collision}"]) == \
        base[:base.index("collision")] + ["tracer"] + base[base.index("collision"):]
    # two placed after one neighbour keep config order; a place may name a placed process
    two = _order(["+a={_target_: m.A, after: drag}", "+b={_target_: m.B, after: drag}",
                  "+c={_target_: m.C, before: a}"])
    assert two[two.index("drag"):two.index("drag") + 4] == ["drag", "c", "a", "b"]
    # a process already listed moves to its place
    moved = _order(["+integrator.after=boundaries"])
    assert moved.index("integrator") == moved.index("boundaries") + 1


@pytest.mark.parametrize("overrides, message", [
    (["+t={_target_: m.T, after: colision}"], r"t.after: 'colision' is not in the pipeline .*did you mean collision"),
    (["+t={_target_: m.T, after: drag, before: drag}"], r"t: give one of t.after or t.before"),
    (["+a={_target_: m.A, after: b}", "+b={_target_: m.B, after: a}"], r"form a cycle"),
    (["+t={_target_: m.T, after: t}"], r"t.after: a process cannot be placed after itself"),
    (["+t={_target_: m.T}"], r"t: a process config that is neither in the pipeline nor placed"),
])
def test_a_bad_place_names_its_key(overrides, message):
    with pytest.raises(ConfigError, match=message):
        floesim.Simulation(floesim.compose(overrides), output=False)


def test_a_config_group_left_out_of_the_pipeline_is_quiet(caplog):
    """Retyping ``pipeline`` without collision is how a run drops it: no warning, no error."""
    cfg = floesim.compose(["pipeline=[drag,integrator,boundaries]", "floes.count=4"])
    with caplog.at_level("WARNING"):
        sim = floesim.Simulation(cfg, output=False)
    assert [p.key for p in sim.plugins] == ["drag", "integrator", "boundaries"]
    assert not [r for r in caplog.records if r.levelname == "WARNING"]


class AreaCriterion(FractureCriterion):
    """Fails every floe larger than ``area`` (m²): reads no stress."""
    needs_stress = False

    def __init__(self, area):
        self.area = float(area)

    def failed(self, state, sigma1, sigma2):
        assert sigma1 is None and sigma2 is None
        return state.area > self.area


def test_a_criterion_that_needs_no_stress_runs_without_stress_history():
    cfg = floesim.compose(["floes.count=6", "fracture=default", "stress_history=none", "run.steps=1",
                           "fracture.criterion={_target_: test_plugin_writing.AreaCriterion, area: 1e6}",
                           "fracture.every=1"])
    sim = floesim.Simulation(cfg, output=False)
    assert "stress_history" not in [p.key for p in sim.plugins]
    n, large = sim.state.n, int((sim.state.area > 1e6).sum())
    assert large > 0
    sim.run(progress=False)
    assert sim.state.n > n  # the large floes broke
    # a stress criterion still demands its field, with the remedy
    cfg = floesim.compose(["floes.count=6", "fracture=default", "stress_history=none"])
    with pytest.raises(ConfigError, match="fracture.stress: accumulated stress needs the stress_history process"):
        floesim.Simulation(cfg, output=False)


def test_rigid_children_carry_their_parents_momenta():
    """``state.add(motion="rigid")``: two halves of a spinning, drifting square move on as its
    parts, so momentum, angular momentum about the origin and kinetic energy sum to the parent's
    (to round-off)."""
    state = floesim.FloeState(920.0)
    state.add([square(500.0, 300.0, 2000.0)], 1.5, u=0.2, v=-0.1, omega=3e-4)
    def totals(rows):
        m, I = state.mass[rows], state.inertia[rows]
        x, y, u, v, w = (getattr(state, k)[rows] for k in ("x", "y", "u", "v", "omega"))
        return np.array([np.sum(m * u), np.sum(m * v), np.sum(I * w + m * (x * v - y * u)),
                         np.sum(0.5 * m * (u * u + v * v) + 0.5 * I * w * w)])
    before = totals(np.array([0]))
    parent = int(state.id[0])
    box = shapely.Polygon(square(500.0, 300.0, 2000.0))
    halves = [shapely.clip_by_rect(box, -1e4, -1e4, 500.0, 1e4), shapely.clip_by_rect(box, 500.0, -1e4, 1e4, 1e4)]
    ids = state.add(halves, 1.5, parents=[[parent], [parent]], motion="rigid", process="test")
    after = totals(state.row_of(ids))
    np.testing.assert_allclose(after, before, rtol=1e-12)
    assert not np.allclose(state.v[state.row_of(ids)], -0.1)  # the spin moves the halves apart
    with pytest.raises(FloeError, match='motion="rigid" needs parents='):
        state.add(halves, 1.5, motion="rigid")


def test_describe_shows_who_hands_what_to_whom():
    """``floesim -v``: each product with its provider and consumers, each plugin floe field with
    its one writer and its readers, as the processes declared them."""
    sim = floesim.Simulation(floesim.compose(["scene=winter", "floes.count=12"]),
                             output=False)
    text = sim.describe()
    assert re.search(r"^  Contacts +collision -> fracture, corner_grinding, welding, ridging, simplification$",
                     text, re.M), text
    assert re.search(r"^  AirTemperature +thermo -> welding$", text, re.M), text
    assert re.search(r"^  CellGrid +grid -> fracture, small_floes$", text, re.M), text
    assert re.search(r"^  stress +collision -> fracture$", text, re.M), text
    assert re.search(r"^  stress_accumulated +stress_history -> -$", text, re.M), text
    # the table is what the board holds: a consumer gets the provider's object itself
    from floesim.engine.products import Contacts
    welding = next(p for p in sim.plugins if p.key == "welding")
    assert sim.products.get(welding, Contacts) is next(p for p in sim.plugins if p.key == "collision").contacts


class Token:
    """A product type of the tests below."""


class Maker(floesim.Plugin):
    provides = (Token,)

    def make_products(self, simulation):
        self.token = Token()
        return {Token: self.token}


class Taker(floesim.Plugin):
    needs = (floesim_products.Need(Token, before=True, every_step=True, why="it reads each step's token"),)

    @floesim.hookimpl
    def floesim_initialize(self, simulation):
        self.token = simulation.products.get(self, Token)


class MaybeTaker(Taker):
    needs = (floesim_products.Need(Token, optional=True),)


class Writer(floesim.Plugin):
    writes = ("stress",)


class Reader(floesim.Plugin):
    reads = ("nonexistent_field",)


def _sim(*processes):
    return floesim.Simulation(floesim.compose(["floes.count=4", *processes]), output=False)


def test_a_product_is_handed_over_by_type_once_its_needs_are_checked():
    here = "test_plugin_writing"
    sim = _sim(f"+maker={{_target_: {here}.Maker, after: drag}}", f"+taker={{_target_: {here}.Taker, after: maker}}")
    maker, taker = (next(p for p in sim.plugins if p.key == k) for k in ("maker", "taker"))
    assert taker.token is maker.token and sim.products.provider_of(Token) is maker
    cases = [
        ([f"+taker={{_target_: {here}.Taker, after: drag}}"],
         r"taker: needs Token, which no process in the pipeline provides \(it reads each step's token\)"),
        ([f"+maker={{_target_: {here}.Maker, after: taker}}", f"+taker={{_target_: {here}.Taker, after: drag}}"],
         r"taker: needs Token from maker, which must come before it in pipeline"),
        ([f"+maker={{_target_: {here}.Maker, after: drag, every: 5}}",
          f"+taker={{_target_: {here}.Taker, after: maker}}"],
         r"taker: needs Token from maker on every step \(maker.every: 1, got IterationInterval\(5\)\)"),
        ([f"+maker={{_target_: {here}.Maker, after: drag}}", f"+again={{_target_: {here}.Maker, after: maker}}"],
         r"pipeline: again and maker both provide Token; keep one"),
        ([f"+writer={{_target_: {here}.Writer, after: drag}}"],
         r"collision: writes floe field 'stress', already written by writer"),
        ([f"+reader={{_target_: {here}.Reader, after: drag}}"],
         r"reader: reads floe field 'nonexistent_field', which no process in the pipeline makes"),
    ]
    for overrides, message in cases:
        with pytest.raises(ConfigError, match=message):
            _sim(*overrides)
    # an optional need no process meets hands over None; asking for an undeclared product is an error
    sim = _sim(f"+taker={{_target_: {here}.MaybeTaker, after: drag}}")
    taker = next(p for p in sim.plugins if p.key == "taker")
    assert taker.token is None
    with pytest.raises(ConfigError, match=r"taker: asks for Contacts without declaring it in needs"):
        sim.products.get(taker, floesim_products.Contacts)

"""The sweep's sampling: a seed per (puddle, source) and spp fixed from the slab model (no rendering)."""

import itertools

import numpy as np
import pytest
from polarwater_experiments.validation.cases import (
    SOURCES,
    SWEEP,
    SWEEP_MAX_SPP_FACTOR,
    SWEEP_REFERENCE_RETURN,
    ValidationConfig,
)
from polarwater_experiments.validation.measure import predicted_return, sweep_seed, sweep_spp
from polarwater_experiments.validation.models import MODELS
from polarwater_experiments.validation.runs import sweep_puddle

BASE = 256


def test_spp_rule_equalizes_the_expected_relative_standard_error():
    ref = SWEEP_REFERENCE_RETURN
    target = 1 / np.sqrt(ref * BASE)  # expected relative SE of a puddle returning `ref` at BASE spp
    for p in np.geomspace(ref / SWEEP_MAX_SPP_FACTOR, ref, 25):
        spp = sweep_spp(BASE, p)
        assert spp & (spp - 1) == 0  # a power of two
        # rounding to a power of two in log2 costs at most a factor 2 ** 0.25 in SE
        assert target / 2**0.25 - 1e-12 <= 1 / np.sqrt(p * spp) <= target * 2**0.25 + 1e-12
    assert sweep_spp(BASE, 0.9) == BASE  # bright puddles keep the base
    assert sweep_spp(BASE, 1e-3) == SWEEP_MAX_SPP_FACTOR * BASE  # clamped
    returns = np.geomspace(1e-3, 1.0, 40)
    assert np.all(np.diff([sweep_spp(BASE, p) for p in returns]) <= 0)
    with pytest.raises(ValueError, match="sweep_spp"):
        sweep_spp(BASE, 0.0)


def test_sweep_spp_comes_from_the_slab_model_of_each_puddle():
    # puddle 1 (tau 0.1, albedo 0.99, black bottom) returns ~6 %: 4x the samples; puddle 0 (~65 %): base
    returns = [predicted_return(slab) for slab in SWEEP]
    assert 0.05 < returns[1] < 0.07 and 0.6 < returns[0] < 0.7
    spp = [sweep_spp(BASE, p) for p in returns]
    assert spp[1] == 4 * BASE and spp[0] == BASE
    assert len(set(spp)) > 1


def test_sweep_seeds_are_distinct_per_puddle_and_source_and_reproducible():
    pairs = list(itertools.product(range(len(SWEEP)), SOURCES))
    seeds = [sweep_seed(0, i, name) for i, name in pairs]
    assert seeds == [sweep_seed(0, i, name) for i, name in pairs]
    # every seed a render or a meter uses (s, s + 17 + 7919 k, s + 18 + 7919 k) is used once only
    used = [
        s + offset
        for s in seeds
        for offset in [0, *(17 + 7919 * k for k in range(8)), *(18 + 7919 * k for k in range(8))]
    ]
    assert len(set(used)) == len(used)
    assert max(used) < 2**32
    assert sweep_seed(1, 0, "perp80") != sweep_seed(0, 0, "perp80")
    with pytest.raises(ValueError, match="sweep_seed"):
        sweep_seed(0, 0, "nope")


def test_sweep_seeds_give_uncorrelated_mitsuba_samples(mi):
    # the independent sampler's streams for the same source in two puddles (the old scheme used one seed)
    def stream(seed):
        sampler = mi.load_dict({"type": "independent"})
        sampler.seed(seed, 4096)
        return np.array(sampler.next_1d())

    a, b = (stream(sweep_seed(0, i, "perp80")) for i in (0, 1))
    assert abs(np.corrcoef(a, b)[0, 1]) < 4 / np.sqrt(a.size)
    assert np.array_equal(stream(sweep_seed(0, 1, "perp80")), b)


def test_sweep_puddle_renders_each_source_with_its_seed_and_the_ruled_spp(monkeypatch):
    calls = []

    def fake_mu(mi, config, slab, source, sky, seed=0):
        calls.append(("mu", seed))
        return {"mu_total": 0.0}

    def fake_case(mi, config, name, source, slab, spp, mu=None, lobe=None, half_width_deg=None, seed=None):
        calls.append(("case", name, spp, seed))
        model = {k: [0.0] for k in ("perp", "par", "rel_error_perp", "rel_error_par")}
        return {"render": {"spp": spp}, **{key: model for key in MODELS}}

    from polarwater_experiments.validation import runs  # where sweep_puddle looks them up

    monkeypatch.setattr(runs, "measure_mu", fake_mu)
    monkeypatch.setattr(runs, "measure_case", fake_case)
    config = ValidationConfig.create()
    entry = sweep_puddle(None, config, SWEEP[1], (1.0, 0.0), index=1)
    assert entry["spp"] == 4 * config.sweep_spp
    cases = [c for c in calls if c[0] == "case"]
    assert [c[1] for c in cases] == list(SOURCES)
    assert {c[2] for c in cases} == {4 * config.sweep_spp}
    assert [c[3] for c in cases] == [sweep_seed(config.seed, 1, n) for n in SOURCES]
    assert [c[1] for c in calls if c[0] == "mu"] == [s + 17 for s in (c[3] for c in cases)]
